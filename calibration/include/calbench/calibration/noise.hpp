// Noise statistics: Allan deviation (IEEE Std 952/1554), noise density of an integrating
// meter, and the SNR gain of summed sensors.
#pragma once

#include <cstddef>
#include <span>
#include <vector>

namespace calbench::calibration {

struct AllanPoint {
  double tau_s = 0;
  double deviation = 0;   // same unit as the data
  std::size_t terms = 0;  // number of squared differences averaged
};

// Non-overlapping Allan deviation at tau = m tau0.
double allan_deviation(std::span<const double> data, double tau0_s, std::size_t m);
// Overlapping Allan deviation at tau = m tau0.
double overlapping_allan_deviation(std::span<const double> data, double tau0_s, std::size_t m);
// Overlapping deviation at octave-spaced m = 1, 2, 4, ... while at least one term remains.
std::vector<AllanPoint> overlapping_allan_curve(std::span<const double> data, double tau0_s);

// An integrating converter with integration time T has an equivalent noise bandwidth 1/(2T):
// density = rms sqrt(2 T), in (unit of rms)/sqrt(Hz).
double noise_density_from_rms(double rms, double integration_time_s);

// N identical sensors summed, uncorrelated noise: SNR gain 10 log10(N) dB (9.54 dB for 9).
double summed_sensors_snr_gain_db(std::size_t sensor_count);

// Measured SNR gain of a summed sensor against one of its elements, both as signal / noise.
double snr_gain_db(double signal_sum, double noise_sum, double signal_single, double noise_single);

double mean_of(std::span<const double> data);
double sample_std_dev_of(std::span<const double> data);

}  // namespace calbench::calibration
