// Forward model of a three-axis analogue accelerometer: what a channel outputs for a given
// specific force. The simulator's physics and the tests' synthetic data both come from here,
// so that "recovers the configured parameters" compares against one definition.
#pragma once

#include <cstdint>
#include <optional>
#include <random>
#include <vector>

#include "calbench/calibration/types.hpp"

namespace calbench::calibration {

struct ChannelModel {
  double offset_v = 0;             // output at 0 g
  double sensitivity_v_per_g = 1;  // K1
  double k2_g_per_g2 = 0;
  double k3_g_per_g3 = 0;
  double noise_density_g_per_sqrt_hz = 0;  // white noise referred to the input
};

class NormalSource;

// A multisensor of N elements summed by an amplifier (the paper's nine ADXL335 in parallel):
// each element has its own offset, sensitivity and noise density per channel, and the amplifier
// scales their sum so that the output keeps the channel's offset and sensitivity (the
// SensorModel's, which the calibration recovers). Its noise is then the elements' noise summed:
// independent elements, of equal sensitivity and density n, give n / sqrt(N) at the input, the
// 10 log10(N) dB SNR gain. A noise common to every element (supply, vibration) is not averaged
// out. One element's own output, times reference_gain, is the single-sensor reference.
struct ElementChannel {
  double offset_v = 1.5;
  double sensitivity_v_per_g = 0.3;
  double noise_density_g_per_sqrt_hz = 150e-6;
};

struct Multisensor {
  std::vector<std::array<ElementChannel, 3>> elements;
  std::array<double, 3> common_noise_density_g_per_sqrt_hz{};
  std::size_t reference_element = 0;
  double reference_gain = 1;

  // Standard deviation of one reading of the summed output and of the reference, integrated
  // over T (bandwidth 1/(2T)), in volts, for the channel's output sensitivity k1_v_per_g.
  double sum_noise_v(Axis c, double k1_v_per_g, double integration_time_s) const;
  double reference_noise_v(Axis c, double integration_time_s) const;
  // The sum's input-referred noise against the reference's, as an SNR gain in dB: what a
  // noise measurement should find (10 log10 N for equal, independent elements).
  double expected_snr_gain_db(Axis c) const;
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

  // Present: the output is the amplified sum of these elements (reading_noise_v is then theirs,
  // and channel[c].noise_density_g_per_sqrt_hz is not used), and a reference can be read.
  std::optional<Multisensor> multisensor;
  // One noisy reading of channel c, and of the reference element's channel c (throws without
  // a multisensor). Without a multisensor sample_v draws one normal per reading.
  double sample_v(Axis c, const Vector3& f_g, double integration_time_s,
                  NormalSource& noise) const;
  double reference_sample_v(Axis c, const Vector3& f_g, double integration_time_s,
                            NormalSource& noise) const;
};

// The paper's nine-ADXL335 multisensor: offsets 8.58 / 8.47 / 8.65 V, sensitivities
// 1.58 / 1.62 / 1.66 V/g, ADXL335 noise 150 / 150 / 300 ug/sqrt(Hz) divided by the sqrt(9)
// gain of the parallel connection. Perfectly linear and aligned.
SensorModel paper_multisensor();

// N ADXL335 (data sheet, Vs = 3 V: 300 mV/g, 270..330; 0 g at 1.5 V, X and Y +/- 0.15 V,
// Z +/- 0.3 V; noise 150 / 150 / 300 ug/sqrt(Hz)), each element's sensitivity and offset drawn
// uniformly within sensitivity_spread (relative) and the offset tolerance from `seed`.
Multisensor adxl335_multisensor(std::size_t count, std::uint64_t seed,
                                double sensitivity_spread = 0.1, double offset_spread = 1.0);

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
