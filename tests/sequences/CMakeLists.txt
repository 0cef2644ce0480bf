file(GLOB sequences_test_sources CONFIGURE_DEPENDS *.cpp)
add_executable(test_sequences ${sequences_test_sources})
target_link_libraries(test_sequences PRIVATE calbench_sequences calbench_instruments
                      GTest::gtest_main GTest::gmock calbench_warnings)
target_compile_definitions(test_sequences PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(test_sequences DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 60)
