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

// The measured SNR gain of a summed multisensor against one of its elements from readings of
// both at rest (a dwell): the ratio of the element's input-referred noise variance to the sum's,
// (sd_single / K_single)^2 / (sd_sum / K_sum)^2, in dB. For white noise each sample variance is
// chi-square with n - 1 dof, so the ratio over the true one is F(n_single - 1, n_sum - 1): the
// confidence interval follows from its quantiles. N independent, equal elements give 10 log10 N.
struct SnrGainEstimate {
  double gain_db = 0;
  double low_db = 0, high_db = 0;  // the confidence interval
  double confidence = 0.95;
  std::size_t sum_readings = 0, single_readings = 0;
  double sum_noise_g = 0;     // input-referred standard deviations of one reading
  double single_noise_g = 0;
  std::size_t elements = 0;
  double expected_db = 0;     // 10 log10(elements)
  bool expected_inside = false;
};
SnrGainEstimate measured_snr_gain(std::span<const double> sum_v, double sum_v_per_g,
                                  std::span<const double> single_v, double single_v_per_g,
                                  std::size_t elements, double confidence = 0.95);

double mean_of(std::span<const double> data);
double sample_std_dev_of(std::span<const double> data);

}  // namespace calbench::calibration
