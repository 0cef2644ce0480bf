# Unit tests need no peer; the link tests run peers on loopback TCP and pseudo-terminals.
file(GLOB instruments_test_sources CONFIGURE_DEPENDS *.cpp)
add_executable(test_instruments ${instruments_test_sources})
target_link_libraries(test_instruments PRIVATE calbench_instruments GTest::gtest_main GTest::gmock
                      PkgConfig::MODBUS calbench_warnings)
target_compile_definitions(test_instruments PRIVATE
  CALBENCH_INSTRUMENTS_TEST_DIR="${CMAKE_CURRENT_SOURCE_DIR}")
gtest_discover_tests(test_instruments DISCOVERY_TIMEOUT 30 PROPERTIES TIMEOUT 120)
