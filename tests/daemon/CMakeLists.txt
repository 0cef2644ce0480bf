add_executable(test_engine test_plan.cpp test_journal.cpp test_run_files.cpp
               test_campaign_motion.cpp test_campaign_retry.cpp test_campaign_resume.cpp
               test_campaign_io_errors.cpp test_tumble_convention.cpp test_report_marks.cpp
               test_budget_inputs.cpp test_report_noise.cpp)
target_link_libraries(test_engine PRIVATE calbench_engine GTest::gtest_main calbench_warnings)
target_compile_definitions(test_engine PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(test_engine)

# The Manager against a fake bench (tests/daemon/fake_bench_io.hpp).
add_executable(test_manager test_manager.cpp)
target_link_libraries(test_manager PRIVATE calbench_engine GTest::gtest_main calbench_warnings)
target_compile_definitions(test_manager PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(test_manager PROPERTIES TIMEOUT 120)

# The report of a real run (calbench-sim + calbenchd) rendered by headless Chromium: it holds
# every number of calibration.json and prints to A4 PDF; skipped (77) without chromium.
if(TARGET calbench-sim AND TARGET calbenchd)
  add_test(NAME report.chromium_render
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_report_render.py)
  set_tests_properties(report.chromium_render PROPERTIES
    ENVIRONMENT "CALBENCH_SIM=$<TARGET_FILE:calbench-sim>;CALBENCH_DAEMON=$<TARGET_FILE:calbenchd>;CALBENCH_SOURCE_DIR=${PROJECT_SOURCE_DIR};CALBENCH_ARTIFACT_DIR=${CMAKE_CURRENT_BINARY_DIR}/artifacts;PYTHONDONTWRITEBYTECODE=1"
    SKIP_RETURN_CODE 77
    TIMEOUT 180)
endif()
