#include "calbench/calibration/sensor_model.hpp"

#include <cmath>
#include <numbers>

namespace calbench::calibration {

double SensorModel::sensed_g(Axis c, const Vector3& f_g) const {
  const Vector3& d = axis_direction[index_of(c)];
  return d[0] * f_g[0] + d[1] * f_g[1] + d[2] * f_g[2];
}

double SensorModel::noiseless_output_v(Axis c, const Vector3& f_g) const {
  const ChannelModel& m = channel[index_of(c)];
  const double a = sensed_g(c, f_g);
  return m.offset_v +
         m.sensitivity_v_per_g * (a + m.k2_g_per_g2 * a * a + m.k3_g_per_g3 * a * a * a);
}

Vector3 SensorModel::noiseless_output_v(const Vector3& f_g) const {
  return {noiseless_output_v(Axis::x, f_g), noiseless_output_v(Axis::y, f_g),
          noiseless_output_v(Axis::z, f_g)};
}

double SensorModel::reading_noise_v(Axis c, double integration_time_s) const {
  const ChannelModel& m = channel[index_of(c)];
  if (integration_time_s <= 0) return 0;
  const double bandwidth_hz = 1.0 / (2.0 * integration_time_s);
  return m.noise_density_g_per_sqrt_hz * std::sqrt(bandwidth_hz) * m.sensitivity_v_per_g;
}

SensorModel paper_multisensor() {
  constexpr double parallel_gain = 3.0;  // sqrt(9 sensors)
  SensorModel s;
  s.channel[0] = {8.58, 1.58, 0, 0, 150e-6 / parallel_gain};
  s.channel[1] = {8.47, 1.62, 0, 0, 150e-6 / parallel_gain};
  s.channel[2] = {8.65, 1.66, 0, 0, 300e-6 / parallel_gain};
  return s;
}

double NormalSource::next() {
  if (has_spare_) {
    has_spare_ = false;
    return spare_;
  }
  // 53 random bits into (0, 1]: never log(0).
  auto uniform = [this] {
    return (static_cast<double>(engine_() >> 11) + 1.0) * (1.0 / 9007199254740992.0);
  };
  const double u1 = uniform();
  const double u2 = uniform();
  const double r = std::sqrt(-2.0 * std::log(u1));
  const double t = 2.0 * std::numbers::pi * u2;
  spare_ = r * std::sin(t);
  has_spare_ = true;
  return r * std::cos(t);
}

}  // namespace calbench::calibration
