#include "calbench/simulator/environment_model.hpp"

#include <algorithm>
#include <cmath>
#include <numbers>

namespace calbench::simulator {
namespace {

// The transmitter refreshes its registers once per this many physical seconds (the SHT20 class
// of element converts in well under a second; the transmitters poll it about once a second).
constexpr double update_period_s = 1.0;

std::uint64_t splitmix64(std::uint64_t x) {
  x += 0x9E3779B97F4A7C15ull;
  x = (x ^ (x >> 30)) * 0xBF58476D1CE4E5B9ull;
  x = (x ^ (x >> 27)) * 0x94D049BB133111EBull;
  return x ^ (x >> 31);
}

double unit_interval(std::uint64_t bits) {  // (0, 1)
  return (static_cast<double>(bits >> 11) + 0.5) / 9007199254740992.0;
}

}  // namespace

double EnvironmentModel::physical_s(double real_s) const {
  return time_.scale > 0 ? real_s / time_.scale : real_s;
}

double EnvironmentModel::noise(double t_s, std::uint64_t stream) const {
  const auto tick = static_cast<std::uint64_t>(std::max(0.0, std::floor(t_s / update_period_s)));
  const std::uint64_t key = splitmix64(seed_ ^ splitmix64(tick * 2 + stream));
  // Box-Muller from two independent uniforms of the same key.
  const double u1 = unit_interval(splitmix64(key));
  const double u2 = unit_interval(splitmix64(key ^ 0xD1B54A32D192ED03ull));
  return std::sqrt(-2.0 * std::log(u1)) * std::cos(2.0 * std::numbers::pi * u2);
}

double EnvironmentModel::temperature_degc(double real_s) const {
  const double t = physical_s(real_s);
  const double hours = t / 3600.0;
  return options_.start_temperature_degc + options_.temperature_drift_degc_per_h * hours +
         options_.temperature_wander_degc *
             std::sin(2.0 * std::numbers::pi * t / options_.wander_period_s) +
         options_.temperature_noise_degc * noise(t, 0);
}

double EnvironmentModel::relative_humidity_pct(double real_s) const {
  const double t = physical_s(real_s);
  const double hours = t / 3600.0;
  const double rh = options_.start_relative_humidity_pct +
                    options_.humidity_drift_pct_per_h * hours +
                    options_.humidity_wander_pct *
                        std::cos(2.0 * std::numbers::pi * t / options_.wander_period_s) +
                    options_.humidity_noise_pct * noise(t, 1);
  return std::clamp(rh, 0.0, 100.0);
}

}  // namespace calbench::simulator
