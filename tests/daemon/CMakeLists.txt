add_executable(test_engine test_plan.cpp test_plan_motion.cpp test_campaign_together.cpp test_journal.cpp test_run_files.cpp
               test_campaign_motion.cpp test_campaign_retry.cpp test_campaign_resume.cpp
               test_campaign_io_errors.cpp test_tumble_convention.cpp test_report_marks.cpp
               test_records.cpp test_campaign_heartbeat.cpp
               test_budget_inputs.cpp test_report_noise.cpp test_run_files_stream.cpp
               test_readings_csv_sink.cpp test_run_recorder.cpp test_conditions.cpp)
target_link_libraries(test_engine PRIVATE calbench_engine GTest::gtest_main calbench_warnings)
target_compile_definitions(test_engine PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(test_engine)

# The Manager against a fake bench (tests/daemon/fake_bench_io.hpp).
add_executable(test_manager test_manager.cpp test_run_info.cpp test_run_log.cpp test_watchdog_check.cpp)
target_link_libraries(test_manager PRIVATE calbench_engine GTest::gtest_main calbench_warnings)
target_compile_definitions(test_manager PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(test_manager PROPERTIES TIMEOUT 120)

# check_bench on pseudo-terminals.
target_sources(test_manager PRIVATE test_bench_check.cpp)

# The report's pages against the kept ones (tests/daemon/data/report-golden/).
target_sources(test_engine PRIVATE test_report_golden.cpp)
# The report's number formats: what printf writes.
target_sources(test_engine PRIVATE test_report_numbers.cpp)
# Annex A of a 3240-position run: the numbers of the calibration's text.
target_sources(test_engine PRIVATE test_report_annex.cpp)
# The report as a certificate, and as a draft (issue 23 item 6).
target_sources(test_engine PRIVATE test_report_certificate.cpp)
# The meters' calibration certificates over their data sheets, the block from the store (item 5).
target_sources(test_engine PRIVATE test_report_equipment.cpp)

# `calbench calibrate --run` with malformed run.json files, the real executable.
add_executable(test_calibrate_run_cli test_calibrate_run_cli.cpp)
target_link_libraries(test_calibrate_run_cli PRIVATE GTest::gtest_main calbench_warnings)
target_compile_definitions(test_calibrate_run_cli PRIVATE
  CALBENCH_BIN="$<TARGET_FILE:calbench>" CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(test_calibrate_run_cli calbench)
gtest_discover_tests(test_calibrate_run_cli)

# The webhook's poster (daemon/run/webhook_sink.hpp) against a silent receiver on loopback.
add_executable(test_webhook_poster test_webhook_poster.cpp)
target_link_libraries(test_webhook_poster PRIVATE calbench_engine GTest::gtest_main calbench_warnings)
gtest_discover_tests(test_webhook_poster PROPERTIES TIMEOUT 60)

# The record store's sink: StoredRun from a run directory, the store writer on a real SQLite
# store (a database away, caught up later), the manager's DUT and equipment checks.
add_executable(test_store_sink test_store_sink.cpp test_manager_records.cpp
               test_manager_resume_records.cpp)
target_link_libraries(test_store_sink PRIVATE calbench_engine GTest::gtest_main calbench_warnings)
target_compile_definitions(test_store_sink PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(test_store_sink PROPERTIES TIMEOUT 120)

# The lab's records API (daemon/server/http_records.*, dut_history.*) on a real SQLite store:
# requests in, answers out, no socket.
add_executable(test_http_records test_http_records.cpp
               ${PROJECT_SOURCE_DIR}/daemon/server/http_records.cpp
               ${PROJECT_SOURCE_DIR}/daemon/server/dut_history.cpp
               ${PROJECT_SOURCE_DIR}/daemon/server/http_messages.cpp)
target_include_directories(test_http_records PRIVATE ${PROJECT_SOURCE_DIR}/daemon/server)
target_link_libraries(test_http_records PRIVATE calbench_store calbench_calibration calbench_jsonio
                      calbench_tables calbench_asio GTest::gtest_main calbench_warnings)
gtest_discover_tests(test_http_records)

# What recording a run into the record store costs the engine: the engine with and without the
# store sink, alternated in one sitting (a benchmark printing figures; `make bench` runs it).
add_executable(bench_store_sink bench_store_sink.cpp)
target_link_libraries(bench_store_sink PRIVATE calbench_engine calbench_test_postgres
                      calbench_warnings)
target_compile_definitions(bench_store_sink PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")

# The table of a DUT's history (daemon/tables/history_table.cpp) from the API's history
# (daemon/server/dut_history.cpp): as kept (tests/daemon/data/history-tables.txt), and calbenchd's
# text/plain table the same as the table of its JSON.
add_executable(test_records_history test_records_history.cpp
               ${PROJECT_SOURCE_DIR}/daemon/server/dut_history.cpp)
target_include_directories(test_records_history PRIVATE ${PROJECT_SOURCE_DIR}/daemon/server)
target_link_libraries(test_records_history PRIVATE calbench_tables calbench_store
                      calbench_calibration GTest::gtest_main calbench_warnings)
target_compile_definitions(test_records_history PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(test_records_history)

# What a run's end costs after its last sweep is journaled: the run's files as the sinks write
# them, on a copy of a kept run directory (a benchmark printing figures).
add_executable(bench_run_end bench_run_end.cpp)
target_link_libraries(bench_run_end PRIVATE calbench_engine calbench_warnings)
