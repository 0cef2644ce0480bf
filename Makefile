# Thin wrapper: install what is missing, configure, build, run. CMake does the real work.
BUILD_DIR ?= build
JOBS ?= $(shell nproc)

# Debian 12 packages the build and the tests need. `dpkg -s` first: apt runs only when one is
# missing, so a prepared machine is not touched. Installed with --no-install-recommends, so
# whatever the tests use must be listed here or be a Depends of something listed: pymodbus 3.0
# imports serial_asyncio for its serial client and server, but python3-pymodbus only recommends
# python3-serial-asyncio. The ctest `environment.test_dependencies` checks every module the
# test scripts import against this list (tests/environment/check_test_dependencies.py).
# The record store (store/): libsqlite3-dev and libpq-dev recommend nothing; postgresql-15 (the
# tests' private cluster, tests/support/postgres_cluster.hpp) recommends only sysstat, which
# nothing here uses.
PACKAGES := cmake g++ make pkg-config ccache \
  libboost-dev libboost-system-dev libmodbus-dev nlohmann-json3-dev libeigen3-dev \
  libcli11-dev libspdlog-dev libfmt-dev libsystemd-dev \
  libgtest-dev libgmock-dev libbenchmark-dev \
  python3 python3-pymodbus python3-serial python3-serial-asyncio python3-pyvisa \
  python3-pyvisa-py socat \
  chromium chromium-driver python3-selenium libjs-chart.js poppler-utils \
  libsqlite3-dev libpq-dev postgresql-15
# Only `make format` needs it (it pulls in LLVM): installed by that target, not by `make deps`.
FORMAT_PACKAGES := clang-format

# valijson comes as headers only: its Debian package depends on Qt5 and Poco for adapters
# calbench does not use, so it is unpacked into the build tree instead of installed.
VALIJSON_DIR := $(BUILD_DIR)/third_party/valijson

.PHONY: all deps configure build demo test bench format clean sanitize sanitize-address sanitize-thread fuzz

all: build

# `dpkg -s` alone is not enough: it succeeds for a package removed but whose conffiles remain.
define install_missing
missing=""; for p in $(1); do \
  [ "$$(dpkg-query -W -f='$${db:Status-Status}' $$p 2>/dev/null)" = installed ] || missing="$$missing $$p"; \
done; \
if [ -n "$$missing" ]; then \
  echo "installing:$$missing"; \
  apt-get update -qq && DEBIAN_FRONTEND=noninteractive apt-get install -y -qq --no-install-recommends $$missing; \
fi
endef

deps:
	@$(call install_missing,$(PACKAGES))
	@if [ ! -f $(VALIJSON_DIR)/usr/include/valijson/validator.hpp ]; then \
	  mkdir -p $(VALIJSON_DIR) && cd $(VALIJSON_DIR) && \
	  { apt-get download libvalijson-dev >/dev/null 2>&1 || { apt-get update -qq && apt-get download libvalijson-dev; }; } && \
	  dpkg-deb -x libvalijson-dev_*.deb . && rm -f libvalijson-dev_*.deb; \
	fi

configure: deps
	@if [ ! -f $(BUILD_DIR)/CMakeCache.txt ]; then \
	  cmake -S . -B $(BUILD_DIR) -DVALIJSON_INCLUDE_DIR=$(abspath $(VALIJSON_DIR))/usr/include; fi

build: configure
	cmake --build $(BUILD_DIR) -j $(JOBS)

# The simulated bench and the daemon on free loopback ports, the paper's sequence through the
# CLI with its progress bar, the calibration table and the report's path (daemon/demo.sh).
demo: build
	@./daemon/demo.sh $(BUILD_DIR)

# One test more than cores: the end-to-end tests spend much of their time waiting on their
# processes' replies and the simulator's clock.
TEST_JOBS ?= $(shell echo $$(( $$(nproc) + 1 )))

test: build
	cd $(BUILD_DIR) && ctest --output-on-failure -j $(TEST_JOBS) --timeout 300

# bench_campaign is left out of `build` (CI does not run it): built here, it runs the paper
# campaign at time scale 0.1 (some 40 s) beside the others.
bench: build
	cmake --build $(BUILD_DIR) -j $(JOBS) --target bench_campaign
	@for b in $(BUILD_DIR)/bin/bench_*; do echo "== $$b"; $$b; done

# --- sanitizer builds and fuzzing (cmake/Sanitizers.cmake, tests/fuzz/) ---
# `make sanitize`: the suite under ASan+UBSan (every UBSan check fatal, float-cast-overflow too)
# in $(ASAN_DIR), then what has threads (the engine's, the manager's and the integration tests,
# the calibration's on several threads at once, the store writer's and the
# sinks' threads, the webhook poster's calbench-hook) under TSan in $(TSAN_DIR). Every process the tests start (calbenchd, calbench-sim, calbench)
# inherits the *SAN_OPTIONS below and writes its reports to DIR/sanitizer-reports/; a run fails
# when a test fails or when any report was written, and prints every report. Not part of `make
# test`: it builds the project twice more. g++'s sanitizer runtimes are Depends of g++ (through
# libgcc-12-dev); they are listed so that a missing one is installed rather than found at link.
SANITIZE_PACKAGES := libasan8 libubsan1 libtsan2
# `make fuzz`: Debian's clang 14 and its compiler-rt (libFuzzer, clang's ASan and UBSan);
# llvm-14 for llvm-symbolizer, which clang only recommends (through llvm-14-dev).
FUZZ_PACKAGES := clang-14 libclang-rt-14-dev llvm-14
ASAN_DIR ?= build-asan
TSAN_DIR ?= build-tsan
FUZZ_DIR ?= build-fuzz
FUZZ_SECONDS ?= 60
FUZZ_TARGETS := readings_csv calibration_json bench_config sequence_plan http_request
TSAN_TARGETS := calbenchd calbench calbench-sim test_calibration_threads test_engine test_manager test_campaign \
  test_daemon_files test_daemon_http test_cli_client test_engine_faults \
  test_store_sink test_webhook_poster test_webhook test_store_records test_records_cli
# The TSan build registers every test but builds only TSAN_TARGETS: the others are left out
# (store.*: the store's own suite, one thread; its writer thread is test_store_sink's).
TSAN_EXCLUDE := _NOT_BUILT$$|^(browser|environment|packaging|simulator|fuzz|store)\.
SANITIZER_EXITCODE := 86

# $(call sanitized_ctest,BUILD_DIR,CTEST_ARGS): ctest with every sanitizer report of every
# process in BUILD_DIR/sanitizer-reports/; fails on a failed test or on any report.
define sanitized_ctest
reports=$(abspath $(1))/sanitizer-reports; rm -rf $$reports; mkdir -p $$reports; \
ASAN_OPTIONS=log_path=$$reports/asan:exitcode=$(SANITIZER_EXITCODE):detect_leaks=1:strict_init_order=1 \
UBSAN_OPTIONS=log_path=$$reports/ubsan:exitcode=$(SANITIZER_EXITCODE):print_stacktrace=1:halt_on_error=1 \
TSAN_OPTIONS=log_path=$$reports/tsan:exitcode=$(SANITIZER_EXITCODE):second_deadlock_stack=1 \
  ctest --test-dir $(1) --output-on-failure -j $(JOBS) --timeout 900 $(2); rc=$$?; \
if [ -n "$$(ls -A $$reports)" ]; then \
  for f in $$reports/*; do echo "===== $$f"; cat "$$f"; done; \
  echo "$(1): $$(ls $$reports | wc -l) sanitizer report(s) in $$reports"; rc=1; \
else echo "$(1): no sanitizer report"; fi; \
exit $$rc
endef

define configure_variant
if [ ! -f $(1)/CMakeCache.txt ]; then \
  cmake -S . -B $(1) -DVALIJSON_INCLUDE_DIR=$(abspath $(VALIJSON_DIR))/usr/include $(2); fi
endef

sanitize:
	@rc=0; $(MAKE) --no-print-directory sanitize-address || rc=1; \
	$(MAKE) --no-print-directory sanitize-thread || rc=1; exit $$rc

sanitize-address: deps
	@$(call install_missing,$(SANITIZE_PACKAGES))
	@$(call configure_variant,$(ASAN_DIR),-DCALBENCH_SANITIZE=address)
	cmake --build $(ASAN_DIR) -j $(JOBS)
	@$(call sanitized_ctest,$(ASAN_DIR),)

sanitize-thread: deps
	@$(call install_missing,$(SANITIZE_PACKAGES))
	@$(call configure_variant,$(TSAN_DIR),-DCALBENCH_SANITIZE=thread)
	cmake --build $(TSAN_DIR) -j $(JOBS) --target $(TSAN_TARGETS)
	@$(call sanitized_ctest,$(TSAN_DIR),-E '$(TSAN_EXCLUDE)')

# Each harness of tests/fuzz for FUZZ_SECONDS, from its seed corpus (tests/fuzz/corpus/NAME, read
# only) and what earlier runs found ($(FUZZ_DIR)/corpus/NAME); a crash, leak or timeout leaves
# its input in $(FUZZ_DIR)/artifacts/NAME/ and fails the target once every harness has run.
fuzz: deps
	@$(call install_missing,$(FUZZ_PACKAGES))
	@$(call configure_variant,$(FUZZ_DIR),-DCMAKE_CXX_COMPILER=clang++-14 -DCALBENCH_FUZZ=ON)
	cmake --build $(FUZZ_DIR) -j $(JOBS) --target $(addprefix fuzz_,$(FUZZ_TARGETS))
	@failed=""; for t in $(FUZZ_TARGETS); do \
	  mkdir -p $(FUZZ_DIR)/corpus/$$t $(FUZZ_DIR)/artifacts/$$t; \
	  echo "== fuzz_$$t for $(FUZZ_SECONDS) s"; \
	  $(FUZZ_DIR)/bin/fuzz_$$t -max_total_time=$(FUZZ_SECONDS) -timeout=30 -print_final_stats=1 \
	    -artifact_prefix=$(abspath $(FUZZ_DIR))/artifacts/$$t/ \
	    $(FUZZ_DIR)/corpus/$$t tests/fuzz/corpus/$$t 2>$(FUZZ_DIR)/fuzz_$$t.log || \
	    { failed="$$failed $$t"; tail -60 $(FUZZ_DIR)/fuzz_$$t.log; }; \
	  grep -E '^(#[0-9]+.*DONE|stat::number_of_executed_units)' $(FUZZ_DIR)/fuzz_$$t.log || true; \
	done; \
	if [ -n "$$failed" ]; then echo "fuzz: crashes in:$$failed (inputs in $(FUZZ_DIR)/artifacts/)"; exit 1; fi
# --- end of sanitizer builds and fuzzing ---

format:
	@$(call install_missing,$(FORMAT_PACKAGES))
	find calibration instruments sequences simulator daemon tests -name '*.cpp' -o -name '*.hpp' | xargs clang-format -i

clean:
	rm -rf $(BUILD_DIR)
