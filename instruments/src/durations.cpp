#include "calbench/instruments/durations.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <stdexcept>

namespace calbench::instruments {

std::chrono::milliseconds timeout_from_seconds(double seconds, std::string_view what) {
  if (!(seconds > 0.0)) {
    throw std::invalid_argument(std::string(what) + " must be a positive number of seconds");
  }
  const double clamped = std::clamp(seconds, min_timeout_s, max_timeout_s);
  return std::chrono::milliseconds(static_cast<long long>(std::llround(clamped * 1000.0)));
}

namespace {

// Up to 3 significant digits, trailing zeros removed: 2 -> "2", 2.5 -> "2.5", 0.1234 -> "0.123".
std::string short_number(double v) {
  char buf[32];
  const int digits = v >= 100 ? 0 : v >= 10 ? 1 : 2;
  std::snprintf(buf, sizeof buf, "%.*f", digits, v);
  std::string s = buf;
  if (s.find('.') != std::string::npos) {
    while (s.back() == '0') s.pop_back();
    if (s.back() == '.') s.pop_back();
  }
  return s;
}

}  // namespace

std::string human_duration(double seconds) {
  if (std::isnan(seconds)) return "NaN s";
  if (std::isinf(seconds)) return seconds > 0 ? "forever" : "-inf s";
  const double a = std::fabs(seconds);
  const std::string sign = seconds < 0 ? "-" : "";
  if (a == 0) return "0 s";
  if (a < 1e-3) return sign + short_number(a * 1e6) + " us";
  if (a < 1.0) return sign + short_number(a * 1e3) + " ms";
  if (a < 600.0) return sign + short_number(a) + " s";
  if (a < 2 * 3600.0) return sign + short_number(a / 60.0) + " min";
  return sign + short_number(a / 3600.0) + " h";
}

std::string human_duration(std::chrono::nanoseconds d) {
  return human_duration(std::chrono::duration<double>(d).count());
}

}  // namespace calbench::instruments
