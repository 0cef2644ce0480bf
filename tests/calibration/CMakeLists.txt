add_executable(test_calibration
  test_tumble.cpp test_paper.cpp test_matrix.cpp test_norm.cpp test_noise.cpp
  test_readings_csv.cpp test_result_json.cpp test_paper_example.cpp test_readings_bom.cpp
  test_result_json_roundtrip.cpp test_uncertainty.cpp test_model_check.cpp test_sample_rows.cpp
  test_result_json_text.cpp test_least_squares.cpp test_working_memory.cpp
  test_monte_carlo_methods.cpp test_model_budget.cpp)
# The reproducibility across mounts (issue 23 item 7).
target_sources(test_calibration PRIVATE test_reproducibility.cpp)
# The coverage study's misses fixed in the budgets (issue 23, Done when).
target_sources(test_calibration PRIVATE test_model_budget_tilt.cpp)
# The budgets' speed-ups against the code they replaced, to the bit (issue 24).
target_sources(test_calibration PRIVATE test_coverage_draws.cpp test_paper_jacobian.cpp)
# test_least_squares.cpp tests the library's internal least-squares core, on Eigen matrices.
target_link_libraries(test_calibration PRIVATE calbench_calibration_io GTest::gtest_main Eigen3::Eigen
                      Threads::Threads
                      calbench_warnings)
target_compile_definitions(test_calibration PRIVATE
  CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}"
  CALBENCH_SHARED_DATASETS="${PROJECT_SOURCE_DIR}/../shared/datasets")
gtest_discover_tests(test_calibration)

# Calibrations on several threads at once, in an executable of their own: `make sanitize`'s
# TSan build runs these, not the single-threaded math of test_calibration.
add_executable(test_calibration_threads test_concurrent_calibration.cpp)
target_link_libraries(test_calibration_threads PRIVATE calbench_calibration_io GTest::gtest_main
                      Threads::Threads calbench_warnings)
target_compile_definitions(test_calibration_threads PRIVATE
  CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(test_calibration_threads)

add_executable(test_calbench_cli test_cli.cpp test_apply_constants.cpp)
target_link_libraries(test_calbench_cli PRIVATE GTest::gtest_main nlohmann_json::nlohmann_json calbench_warnings)
target_compile_definitions(test_calbench_cli PRIVATE
  CALBENCH_BIN="$<TARGET_FILE:calbench>" CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
add_dependencies(test_calbench_cli calbench)
gtest_discover_tests(test_calbench_cli)

add_executable(bench_calibration bench_calibration.cpp)
target_link_libraries(bench_calibration PRIVATE calbench_calibration benchmark::benchmark calbench_warnings)

# The drift and E_n of a device's calibration history (calibration/src/math/drift.cpp).
add_executable(test_drift test_drift.cpp)
target_link_libraries(test_drift PRIVATE calbench_calibration GTest::gtest_main calbench_warnings)
gtest_discover_tests(test_drift)

# The budgets' coverage study in full (issue 23): prints per-quantity coverage.
add_executable(bench_budget_coverage bench_budget_coverage.cpp)
target_link_libraries(bench_budget_coverage PRIVATE calbench_calibration calbench_warnings)
