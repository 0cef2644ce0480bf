# The simulated bench and the daemon of every test below (bench_processes.*), compiled once.
if(TARGET calbench-sim AND TARGET calbenchd)
  add_library(calbench_bench_processes OBJECT bench_processes.cpp)
  target_link_libraries(calbench_bench_processes PRIVATE calbench_client nlohmann_json::nlohmann_json
                        calbench_warnings)
  target_compile_definitions(calbench_bench_processes PRIVATE
                             CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             CALBENCH_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
endif()

# End to end: the real calbench-sim, calbenchd and calbench executables on loopback.
if(TARGET calbench-sim AND TARGET calbenchd)
  add_executable(test_campaign test_campaign.cpp $<TARGET_OBJECTS:calbench_bench_processes>)
  target_link_libraries(test_campaign PRIVATE calbench_client nlohmann_json::nlohmann_json GTest::gtest_main
                        calbench_warnings)
  target_compile_definitions(test_campaign PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             CALBENCH_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(test_campaign calbench-sim calbenchd calbench)
  gtest_discover_tests(test_campaign DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 240)

  # sequences/remount-3axis.json: prompts acknowledged through the API, the reproducibility
  # across mounts in every tumble budget (issue 23 item 7).
  add_executable(test_remount test_remount.cpp $<TARGET_OBJECTS:calbench_bench_processes>)
  target_link_libraries(test_remount PRIVATE calbench_client calbench_engine nlohmann_json::nlohmann_json
                        GTest::gtest_main calbench_warnings)
  target_compile_definitions(test_remount PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             CALBENCH_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(test_remount calbench-sim calbenchd)
  gtest_discover_tests(test_remount DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 240)

  # The bench config's webhook against receivers on loopback (one silent), and bad webhook URLs.
  add_executable(test_webhook test_webhook.cpp $<TARGET_OBJECTS:calbench_bench_processes>)
  target_link_libraries(test_webhook PRIVATE calbench_client nlohmann_json::nlohmann_json
                        GTest::gtest_main calbench_warnings)
  target_compile_definitions(test_webhook PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             CALBENCH_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(test_webhook calbench-sim calbenchd)
  gtest_discover_tests(test_webhook DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 120)

  # The environment sensor end to end: conditions journaled, in the report and the budget.
  add_executable(test_environment test_environment.cpp $<TARGET_OBJECTS:calbench_bench_processes>)
  target_link_libraries(test_environment PRIVATE calbench_client calbench_records
                        nlohmann_json::nlohmann_json GTest::gtest_main calbench_warnings)
  target_compile_definitions(test_environment PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             CALBENCH_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(test_environment calbench-sim calbenchd)
  gtest_discover_tests(test_environment DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 120)

  # What calbenchd leaves on the disk (wire.log, run files' modes and secrets) and the probe.
  add_executable(test_daemon_files test_daemon_files.cpp $<TARGET_OBJECTS:calbench_bench_processes>)
  target_link_libraries(test_daemon_files PRIVATE calbench_client nlohmann_json::nlohmann_json
                        GTest::gtest_main calbench_warnings)
  target_compile_definitions(test_daemon_files PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             CALBENCH_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(test_daemon_files calbench-sim calbenchd calbench)
  gtest_discover_tests(test_daemon_files DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 120)

  # calbenchd against hostile clients, bad command lines and `daemon` objects, SIGHUP and SIGTERM.
  add_executable(test_daemon_http test_api_hostile_clients.cpp test_daemon_lifecycle.cpp
                 test_daemon_operations.cpp daemon_under_test.cpp $<TARGET_OBJECTS:calbench_bench_processes>
                 test_dashboard_session.cpp ${PROJECT_SOURCE_DIR}/daemon/server/web_session.cpp)
  target_include_directories(test_daemon_http PRIVATE ${PROJECT_SOURCE_DIR}/daemon/server)
  target_link_libraries(test_daemon_http PRIVATE calbench_client nlohmann_json::nlohmann_json
                        GTest::gtest_main calbench_warnings)
  target_compile_definitions(test_daemon_http PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             CALBENCH_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(test_daemon_http calbench-sim calbenchd calbench)
  gtest_discover_tests(test_daemon_http DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 120)

  # The calbench client against the real daemon, and without one (daemon/cli: issue 8, 4).
  add_executable(test_cli_client test_cli_client.cpp test_cli_bench.cpp $<TARGET_OBJECTS:calbench_bench_processes>)
  target_link_libraries(test_cli_client PRIVATE calbench_client nlohmann_json::nlohmann_json GTest::gtest_main
                        calbench_warnings)
  target_compile_definitions(test_cli_client PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             CALBENCH_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(test_cli_client calbench-sim calbenchd calbench)
  gtest_discover_tests(test_cli_client DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 120)

  # An idle calbenchd and calbench-sim sleep: their threads' context switches over seconds.
  add_executable(test_idle_wakeups test_idle_wakeups.cpp $<TARGET_OBJECTS:calbench_bench_processes>)
  target_link_libraries(test_idle_wakeups PRIVATE calbench_client nlohmann_json::nlohmann_json
                        GTest::gtest_main calbench_warnings)
  target_compile_definitions(test_idle_wakeups PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             CALBENCH_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(test_idle_wakeups calbench-sim calbenchd)
  gtest_discover_tests(test_idle_wakeups DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 120)

  # The engine's overhead per position at --time-scale 0 (median, p99) and the heap of the run's
  # plan (make_plan in-process): `make bench` prints it.
  add_executable(bench_engine bench_engine.cpp $<TARGET_OBJECTS:calbench_bench_processes>)
  target_link_libraries(bench_engine PRIVATE calbench_client calbench_engine
                        nlohmann_json::nlohmann_json calbench_warnings)
  target_compile_definitions(bench_engine PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             CALBENCH_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")

  # The paper's campaign at --time-scale 0.1 beside its physical limit: not built by default
  # (cmake --build build --target bench_campaign; it takes some 40 s to run).
  add_executable(bench_campaign EXCLUDE_FROM_ALL bench_campaign.cpp $<TARGET_OBJECTS:calbench_bench_processes>)
  target_link_libraries(bench_campaign PRIVATE calbench_client calbench_engine
                        nlohmann_json::nlohmann_json calbench_warnings)
  target_compile_definitions(bench_campaign PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             CALBENCH_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(bench_campaign calbench-sim calbenchd)
endif()

# The record store end to end (issue 22): kill -9 then rebuild, two benches on one private
# PostgreSQL, the database stopped mid-run, the DUT and equipment checks, bad store locations.
if(TARGET calbench-sim AND TARGET calbenchd)
  add_executable(test_store_records test_store_records.cpp $<TARGET_OBJECTS:calbench_bench_processes>
                 daemon_under_test.cpp)
  target_link_libraries(test_store_records PRIVATE calbench_client calbench_store
                        calbench_test_postgres nlohmann_json::nlohmann_json GTest::gtest_main
                        calbench_warnings)
  target_compile_definitions(test_store_records PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             CALBENCH_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(test_store_records calbench-sim calbenchd calbench)
  gtest_discover_tests(test_store_records DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 300)
endif()

# The meters' calibration certificates in the budget and the certificate from the store (issue 23
# item 5): the stated U and k in every model's budget, run.json's record of them, the report.
if(TARGET calbench-sim AND TARGET calbenchd)
  add_executable(test_equipment_certificates test_equipment_certificates.cpp $<TARGET_OBJECTS:calbench_bench_processes>)
  target_link_libraries(test_equipment_certificates PRIVATE calbench_client calbench_store
                        nlohmann_json::nlohmann_json GTest::gtest_main calbench_warnings)
  target_compile_definitions(test_equipment_certificates PRIVATE
                             CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             CALBENCH_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(test_equipment_certificates calbench-sim calbenchd calbench)
  gtest_discover_tests(test_equipment_certificates DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 240)
endif()

# The retry policy against the real executables: every fault kind at every phase, the
# simulator restarted mid-run, a constant channel. Each case a few seconds at time scale 0.
if(TARGET calbench-sim AND TARGET calbenchd)
  add_executable(test_engine_faults test_fault_matrix.cpp test_sim_restart.cpp $<TARGET_OBJECTS:calbench_bench_processes>)
  target_link_libraries(test_engine_faults PRIVATE calbench_client calbench_engine
                        nlohmann_json::nlohmann_json GTest::gtest_main calbench_warnings)
  target_compile_definitions(test_engine_faults PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             CALBENCH_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(test_engine_faults calbench-sim calbenchd)
  gtest_discover_tests(test_engine_faults DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 60)
endif()

# The lab's records through the calbench client (dut, asset, certificate, history) against the
# real calbenchd and calbench-sim: the store the daemon records its runs to.
if(TARGET calbench-sim AND TARGET calbenchd)
  add_executable(test_records_cli test_records_cli.cpp $<TARGET_OBJECTS:calbench_bench_processes>)
  target_link_libraries(test_records_cli PRIVATE calbench_client nlohmann_json::nlohmann_json
                        GTest::gtest_main calbench_warnings)
  target_compile_definitions(test_records_cli PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             CALBENCH_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(test_records_cli calbench-sim calbenchd calbench)
  gtest_discover_tests(test_records_cli DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 120)
endif()

# `calbench history` of a DUT with 1,000 calibrations end to end, layer by layer: `make bench`
# prints it (docs/performance.md).
if(TARGET calbench-sim AND TARGET calbenchd)
  add_executable(bench_records_history bench_records_history.cpp $<TARGET_OBJECTS:calbench_bench_processes>
                 ${PROJECT_SOURCE_DIR}/daemon/server/dut_history.cpp)
  target_include_directories(bench_records_history PRIVATE ${PROJECT_SOURCE_DIR}/daemon/server
                             ${PROJECT_SOURCE_DIR}/store/src)
  target_link_libraries(bench_records_history PRIVATE calbench_client calbench_store
                        calbench_calibration calbench_tables nlohmann_json::nlohmann_json
                        calbench_warnings)
  target_compile_definitions(bench_records_history PRIVATE
                             CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
                             CALBENCH_BIN_DIR="${CMAKE_RUNTIME_OUTPUT_DIRECTORY}")
  add_dependencies(bench_records_history calbench-sim calbenchd calbench)
endif()
