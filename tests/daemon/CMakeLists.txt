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
