#include "calbench/calibration/paper_example.hpp"

#include <cmath>
#include <cstdio>
#include <numbers>

namespace calbench::calibration {

SensorModel paper_example_sensor() {
  SensorModel s = paper_multisensor();
  const std::array<double, 3> paper_additive_v{8.58, 8.47, 8.65};
  const std::array<double, 3> k2_g_per_g2{0.0020, -0.0015, 0.0025};
  for (int c = 0; c < 3; ++c) {
    ChannelModel& m = s.channel[c];
    m.k2_g_per_g2 = k2_g_per_g2[c];
    // The mean over a full turn of K1 K2 a^2 is K1 K2 / 2: take it off so eq. 3 gives Table 1.
    m.offset_v = paper_additive_v[c] - m.sensitivity_v_per_g * m.k2_g_per_g2 / 2.0;
  }
  // A few milliradians of misalignment and cross-axis sensitivity, as on a hand-mounted PCB.
  s.axis_direction = {{{1.0, 0.004, -0.002}, {-0.003, 1.0, 0.005}, {0.002, -0.004, 1.0}}};
  return s;
}

Vector3 paper_example_force_g(Axis axis, double angle_deg) {
  const double t = angle_deg * std::numbers::pi / 180.0;
  Vector3 f{0, 0, 0};
  f[std::size_t(index_of(axis))] = std::cos(t);
  f[std::size_t((index_of(axis) + 1) % 3)] = std::sin(t);
  return f;
}

std::string make_paper_example_csv(const PaperExampleSettings& settings) {
  const SensorModel sensor = paper_example_sensor();
  NormalSource noise(settings.seed);
  std::string csv = "axis,angle_deg,u_x,u_y,u_z,f_x_g,f_y_g,f_z_g\n";
  char row[256];
  for (Axis axis : all_axes) {
    for (int k = 0; k < settings.positions_per_axis; ++k) {
      const double angle_deg = 360.0 * k / settings.positions_per_axis;
      const Vector3 f = paper_example_force_g(axis, angle_deg);
      for (int r = 0; r < settings.readings_per_position; ++r) {
        Vector3 u{};
        for (Axis c : all_axes)
          u[std::size_t(index_of(c))] =
              sensor.noiseless_output_v(c, f) +
              sensor.reading_noise_v(c, settings.integration_time_s) * noise.next();
        std::snprintf(row, sizeof row, "%c,%g,%.7f,%.7f,%.7f,%.9f,%.9f,%.9f\n", name_of(axis),
                      angle_deg, u[0], u[1], u[2], f[0], f[1], f[2]);
        csv += row;
      }
    }
  }
  return csv;
}

}  // namespace calbench::calibration
