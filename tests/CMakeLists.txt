include(GoogleTest)

# Under a sanitizer the processes a test starts run several times slower (TSan 5-15 times):
# every TIMEOUT a folder gives gtest_discover_tests is scaled, so that a bound stays a bound on
# a hang and not on the sanitizer's speed. CALBENCH_SANITIZED comes from cmake/Sanitizers.cmake.
if(CALBENCH_SANITIZED)
  set(CALBENCH_TEST_TIMEOUT_SCALE 6 CACHE STRING "Factor on the tests' TIMEOUT in a sanitizer build")
  function(gtest_discover_tests target)
    set(args ${ARGN})
    list(FIND args TIMEOUT at)
    if(at GREATER -1)
      math(EXPR value_at "${at} + 1")
      list(GET args ${value_at} timeout_s)
      math(EXPR timeout_s "${timeout_s} * ${CALBENCH_TEST_TIMEOUT_SCALE}")
      list(REMOVE_AT args ${value_at})
      list(INSERT args ${value_at} ${timeout_s})
    endif()
    _gtest_discover_tests(${target} ${args})
  endfunction()
endif()

# In-test waits scale the same way (tests/support/test_time.hpp, test_support::within).
include_directories(${CMAKE_CURRENT_SOURCE_DIR}/support)
if(CALBENCH_SANITIZED)
  add_compile_definitions(CALBENCH_TEST_TIME_SCALE=${CALBENCH_TEST_TIMEOUT_SCALE})
endif()

# Each folder below holds the tests of one target; a folder's owner edits only its own file.
foreach(dir support base jsonio store calibration instruments sequences simulator daemon integration benchmarks
    environment browser packaging docs fuzz)
  if(NOT dir IN_LIST CALBENCH_COMPONENTS AND NOT dir MATCHES "support|base|jsonio|store|integration|benchmarks|environment|browser|packaging|docs|fuzz")
    continue()
  endif()
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
