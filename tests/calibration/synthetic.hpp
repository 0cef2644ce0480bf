// Synthetic tumble data for the calibration tests, from the forward sensor model.
#pragma once

#include <cmath>
#include <cstdint>
#include <map>
#include <numbers>
#include <tuple>
#include <vector>

#include "calbench/calibration/paper_example.hpp"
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

// The paper's multisensor with K2 on every channel and a slightly non-orthogonal frame: the
// sensor the 12-parameter matrix model is biased by.
inline SensorModel k2_sensor() {
  SensorModel s = paper_multisensor();
  s.channel[0].k2_g_per_g2 = 0.0021;
  s.channel[1].k2_g_per_g2 = -0.0015;
  s.channel[2].k2_g_per_g2 = 0.0030;
  s.axis_direction = {{{1.0, 0.003, -0.002}, {-0.001, 1.0, 0.0025}, {0.002, -0.0015, 1.0}}};
  return s;
}

// Three tumbles in three planes, `per_axis` positions each, `samples` readings per position.
inline std::vector<Reading> three_plane_readings(const SensorModel& sensor, double noise_v,
                                                 int samples, std::uint64_t seed,
                                                 int per_axis = 36) {
  NormalSource noise(seed);
  std::vector<Reading> readings;
  for (Axis axis : all_axes)
    for (double a : equal_steps_deg(per_axis))
      for (int s = 0; s < samples; ++s) {
        Reading r;
        r.axis_under_test = axis;
        r.angle_deg = a;
        r.specific_force_g = paper_example_force_g(axis, a);
        for (Axis c : all_axes)
          r.output[index_of(c)] =
              sensor.noiseless_output_v(c, *r.specific_force_g) + noise_v * noise.next();
        readings.push_back(r);
      }
  return readings;
}

// Repeated rows of one position (same axis and angle) collapsed into one row as the daemon's
// readings.csv holds it: per channel the mean, the sample standard deviation (n >= 2) and n.
inline std::vector<Reading> as_sample_means(const std::vector<Reading>& readings) {
  std::map<std::tuple<int, double>, std::array<std::vector<double>, 3>> samples;
  std::vector<Reading> rows;
  for (const Reading& r : readings) {
    const auto key = std::tuple{r.axis_under_test ? index_of(*r.axis_under_test) : -1,
                                r.angle_deg.value_or(0.0)};
    if (!samples.contains(key)) rows.push_back(r);
    for (std::size_t c = 0; c < 3; ++c)
      if (r.output[c]) samples[key][c].push_back(*r.output[c]);
  }
  for (Reading& row : rows) {
    const auto& s = samples.at(std::tuple{row.axis_under_test ? index_of(*row.axis_under_test) : -1,
                                          row.angle_deg.value_or(0.0)});
    for (std::size_t c = 0; c < 3; ++c) {
      if (s[c].empty()) continue;
      double mean = 0;
      for (double x : s[c]) mean += x / double(s[c].size());
      row.output[c] = mean;
      row.samples[c] = s[c].size();
      if (s[c].size() >= 2) row.output_sd_v[c] = scatter(s[c]);
    }
  }
  return rows;
}

}  // namespace calbench::calibration::testing
