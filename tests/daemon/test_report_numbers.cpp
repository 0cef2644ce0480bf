// The report's number formats (report::fmt) write what printf writes for the same pattern: the
// patterns it takes through std::to_chars, for numbers of every magnitude, ties, subnormals,
// and the values printf alone writes (NaN, infinities, numbers longer than its buffer).
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <cstdio>
#include <cstring>
#include <limits>
#include <random>
#include <string>
#include <vector>

#include "engine/report_parts.hpp"

namespace calbench::daemon::report {
namespace {

std::string printf_of(double v, const char* pattern) {
  char b[64];
  std::snprintf(b, sizeof b, pattern, v);
  return b;
}

std::vector<double> numbers() {
  std::vector<double> out{0.0,
                          -0.0,
                          0.5,
                          1.5,
                          2.5,
                          -2.5,
                          0.125,
                          0.375,
                          1e-5,
                          9.9999999995e-5,
                          0.000123456,
                          999999.5,
                          9.5,
                          99.95,
                          1.0 / 3,
                          2.0 / 3,
                          123456789.125,
                          1e15,
                          1e16,
                          1e17,
                          1e21,
                          1e22,
                          1e60,
                          1e-300,
                          5e-324,
                          std::numeric_limits<double>::min(),
                          std::numeric_limits<double>::max(),
                          std::numeric_limits<double>::lowest(),
                          std::numeric_limits<double>::epsilon(),
                          std::numeric_limits<double>::quiet_NaN(),
                          -std::numeric_limits<double>::quiet_NaN(),
                          std::numeric_limits<double>::infinity(),
                          -std::numeric_limits<double>::infinity()};
  std::mt19937_64 random(24);
  std::uniform_real_distribution<double> exponent(-30, 30), mantissa(1, 10);
  std::uniform_int_distribution<int> digits(0, 12);
  for (int i = 0; i < 4000; ++i) {
    const double v = mantissa(random) * std::pow(10.0, exponent(random));
    out.push_back(i % 2 ? v : -v);
    // A number a few digits long and its neighbours: where rounding ties and near-ties are.
    const double scale = std::pow(10.0, digits(random));
    const double short_number = std::round(v * scale) / scale + 0.5 / scale;
    out.push_back(short_number);
    out.push_back(std::nextafter(short_number, 0.0));
    out.push_back(std::nextafter(short_number, 1e300));
  }
  for (int i = 0; i < 4000; ++i) {  // any bit pattern
    const std::uint64_t bits = random();
    double v;
    std::memcpy(&v, &bits, sizeof v);
    out.push_back(v);
  }
  return out;
}

TEST(ReportNumbers, FmtWritesWhatPrintfWrites) {
  std::vector<std::string> patterns{"%.6g", "%g", "%f", "%e", "%.6", "%.f", "%5.2f", "%+.3g"};
  for (int precision = 0; precision <= 17; ++precision)
    for (const char conversion : {'g', 'f', 'e'})
      patterns.push_back("%." + std::to_string(precision) + conversion);
  const std::vector<double> values = numbers();
  for (const std::string& pattern : patterns) {
    std::size_t differing = 0;
    for (const double v : values) {
      const std::string expected = printf_of(v, pattern.c_str());
      const std::string got = fmt(v, pattern.c_str());
      if (got != expected && ++differing <= 5)
        ADD_FAILURE() << pattern << " of " << printf_of(v, "%.17g") << ": " << got << " instead of "
                      << expected;
    }
    EXPECT_EQ(differing, 0u) << pattern;
  }
  EXPECT_EQ(fmt(1.0 / 3), printf_of(1.0 / 3, "%.6g"));  // the default pattern
}

}  // namespace
}  // namespace calbench::daemon::report
