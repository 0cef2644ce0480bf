# Thin wrapper: install what is missing, configure, build, run. CMake does the real work.
BUILD_DIR ?= build
JOBS ?= $(shell nproc)

# Debian 12 packages the build and the tests need. `dpkg -s` first: apt runs only when one is
# missing, so a prepared machine is not touched. Installed with --no-install-recommends, so
# whatever the tests use must be listed here or be a Depends of something listed: pymodbus 3.0
# imports serial_asyncio for its serial client and server, but python3-pymodbus only recommends
# python3-serial-asyncio. The ctest `environment.test_dependencies` checks every module the
# test scripts import against this list (tests/environment/check_test_dependencies.py).
PACKAGES := cmake g++ make pkg-config ccache \
  libboost-dev libboost-system-dev libmodbus-dev nlohmann-json3-dev libeigen3-dev \
  libcli11-dev libspdlog-dev libfmt-dev libsystemd-dev \
  libgtest-dev libgmock-dev libbenchmark-dev \
  python3 python3-pymodbus python3-serial python3-serial-asyncio python3-pyvisa \
  python3-pyvisa-py socat \
  chromium chromium-driver python3-selenium libjs-chart.js
# Only `make format` needs it (it pulls in LLVM): installed by that target, not by `make deps`.
FORMAT_PACKAGES := clang-format

# valijson comes as headers only: its Debian package depends on Qt5 and Poco for adapters
# calbench does not use, so it is unpacked into the build tree instead of installed.
VALIJSON_DIR := $(BUILD_DIR)/third_party/valijson

.PHONY: all deps configure build demo test bench format clean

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

test: build
	cd $(BUILD_DIR) && ctest --output-on-failure -j $(JOBS) --timeout 300

# bench_campaign is left out of `build` (CI does not run it): built here, it runs the paper
# campaign at time scale 0.1 (some 40 s) beside the others.
bench: build
	cmake --build $(BUILD_DIR) -j $(JOBS) --target bench_campaign
	@for b in $(BUILD_DIR)/bin/bench_*; do echo "== $$b"; $$b; done

format:
	@$(call install_missing,$(FORMAT_PACKAGES))
	find calibration instruments sequences simulator daemon tests -name '*.cpp' -o -name '*.hpp' | xargs clang-format -i

clean:
	rm -rf $(BUILD_DIR)
