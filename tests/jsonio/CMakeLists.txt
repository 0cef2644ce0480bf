add_executable(test_jsonio test_parse.cpp test_text.cpp)
target_link_libraries(test_jsonio PRIVATE calbench_jsonio GTest::gtest_main calbench_warnings)
target_compile_definitions(test_jsonio PRIVATE CALBENCH_SOURCE_DIR="${PROJECT_SOURCE_DIR}")
gtest_discover_tests(test_jsonio DISCOVERY_TIMEOUT 30)
