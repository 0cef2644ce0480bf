// Durations from configuration values, and durations as people read them in messages.
#pragma once

#include <chrono>
#include <string>
#include <string_view>

namespace calbench::instruments {

inline constexpr double min_timeout_s = 1e-3;    // shorter than any exchange on a real link
inline constexpr double max_timeout_s = 3600.0;  // nothing on a bench waits longer

// seconds -> milliseconds, clamped to [1 ms, 1 h]: a timeout of 1e-9 s must not become 0 ms
// (an immediate timeout) nor 1e308 s an overflow (undefined behaviour, in practice 0 or a
// negative count). std::invalid_argument naming `what` for NaN or a value <= 0.
std::chrono::milliseconds timeout_from_seconds(double seconds, std::string_view what);

// "2 s", "150 ms", "2.5 s", "1.25 ms", "90 s", "2 h": at most 3 significant digits, no
// trailing zeros.
std::string human_duration(double seconds);
std::string human_duration(std::chrono::nanoseconds d);

}  // namespace calbench::instruments
