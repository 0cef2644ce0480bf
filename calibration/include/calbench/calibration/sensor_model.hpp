// Forward model of a three-axis analogue accelerometer: what a channel outputs for a given
// specific force. The simulator's physics and the tests' synthetic data both come from here,
// so that "recovers the configured parameters" compares against one definition.
#pragma once

#include <cstdint>
#include <random>

#include "calbench/calibration/types.hpp"

namespace calbench::calibration {

struct ChannelModel {
  double offset_v = 0;             // output at 0 g
  double sensitivity_v_per_g = 1;  // K1
  double k2_g_per_g2 = 0;
  double k3_g_per_g3 = 0;
  double noise_density_g_per_sqrt_hz = 0;  // white noise referred to the input
};

struct SensorModel {
  std::array<ChannelModel, 3> channel{};
  // Row c: the sensitive direction of channel c in the sensor frame. Identity for a perfect
  // sensor; off-diagonal terms are misalignment and cross-axis sensitivity (rad, g/g).
  Matrix3 axis_direction{{{1, 0, 0}, {0, 1, 0}, {0, 0, 1}}};

  // The specific force channel c senses: the projection of f on its direction.
  double sensed_g(Axis c, const Vector3& f_g) const;
  double noiseless_output_v(Axis c, const Vector3& f_g) const;
  Vector3 noiseless_output_v(const Vector3& f_g) const;
  // Standard deviation of one reading integrated over `integration_time_s` (equivalent noise
  // bandwidth 1/(2T)), in volts.
  double reading_noise_v(Axis c, double integration_time_s) const;
};

// The paper's nine-ADXL335 multisensor: offsets 8.58 / 8.47 / 8.65 V, sensitivities
// 1.58 / 1.62 / 1.66 V/g, ADXL335 noise 150 / 150 / 300 ug/sqrt(Hz) divided by the sqrt(9)
// gain of the parallel connection. Perfectly linear and aligned.
SensorModel paper_multisensor();

// A reproducible standard-normal source: std::mt19937_64 is fully specified by the standard
// and Box-Muller is done here, so a seed gives the same stream with any standard library.
class NormalSource {
 public:
  explicit NormalSource(std::uint64_t seed) : engine_(seed) {}
  double next();

 private:
  std::mt19937_64 engine_;
  bool has_spare_ = false;
  double spare_ = 0;
};

}  // namespace calbench::calibration
