// Synthetic tumble data for the calibration tests, from the forward sensor model.
#pragma once

#include <cmath>
#include <numbers>
#include <vector>

#include "calbench/calibration/sensor_model.hpp"
#include "calbench/calibration/types.hpp"

namespace calbench::calibration::testing {

inline double radians(double deg) { return deg * std::numbers::pi / 180.0; }

// One channel's output for a tumble of its own axis in the input-pendulous plane, by the IEEE
// 1293 model with a cross-coupling term.
struct TumbleTruth {
  double k1_v_per_g = 1.58;
  double k0_g = 0.02;
  double k2_g_per_g2 = 0;
  double k3_g_per_g3 = 0;
  double d_p_rad = 0;
  double d_o_rad = 0;
  double k_ip_g_per_g2 = 0;
  double output_v(double a_i, double a_p, double a_o = 0) const {
    return k1_v_per_g * (k0_g + a_i + k2_g_per_g2 * a_i * a_i + k3_g_per_g3 * a_i * a_i * a_i +
                         d_p_rad * a_p + d_o_rad * a_o + k_ip_g_per_g2 * a_i * a_p);
  }
};

// Sample standard deviation: the observed scatter a reported uncertainty must match.
inline double scatter(const std::vector<double>& v) {
  double m = 0, s = 0;
  for (double x : v) m += x / double(v.size());
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / double(v.size() - 1));
}

inline std::vector<double> equal_steps_deg(int count, double start_deg = 0) {
  std::vector<double> angles;
  for (int k = 0; k < count; ++k) angles.push_back(start_deg + 360.0 * k / count);
  return angles;
}

// Positions of axis X under test, angle only, one reading each (plus optional noise).
inline std::vector<Reading> tumble_readings(const TumbleTruth& truth,
                                            const std::vector<double>& angles_deg,
                                            double noise_v = 0, NormalSource* noise = nullptr,
                                            Axis axis = Axis::x) {
  std::vector<Reading> readings;
  for (double a : angles_deg) {
    Reading r;
    r.axis_under_test = axis;
    r.angle_deg = a;
    double u = truth.output_v(std::cos(radians(a)), std::sin(radians(a)));
    if (noise) u += noise_v * noise->next();
    r.output[std::size_t(index_of(axis))] = u;
    readings.push_back(r);
  }
  return readings;
}

}  // namespace calbench::calibration::testing
