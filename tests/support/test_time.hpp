// The bound of a test's wait on the processes or threads under test.
#pragma once

#include <chrono>

#ifndef CALBENCH_TEST_TIME_SCALE
#define CALBENCH_TEST_TIME_SCALE 1
#endif

namespace calbench::test_support {

// `bound` times CALBENCH_TEST_TIME_SCALE: 1 in a normal build, in a sanitizer build the factor
// on ctest's TIMEOUT (tests/CMakeLists.txt), where the processes under test run 2-15 times
// slower. A wait that ends when its condition holds costs nothing more; the bound stays a bound
// on a hang, never on the sanitizer's speed.
template <class Rep, class Period>
constexpr std::chrono::duration<Rep, Period> within(std::chrono::duration<Rep, Period> bound) {
  return bound * CALBENCH_TEST_TIME_SCALE;
}

}  // namespace calbench::test_support
