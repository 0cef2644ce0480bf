#include "calbench/calibration/noise.hpp"

#include <cmath>
#include <string>

#include "calbench/calibration/statistics.hpp"
#include "calbench/calibration/types.hpp"

namespace calbench::calibration {
namespace {

void check_series(std::span<const double> data, double tau0_s, std::size_t m, std::size_t needed) {
  if (!(tau0_s > 0)) throw CalibrationError("Allan deviation: tau0 must be positive");
  if (m == 0) throw CalibrationError("Allan deviation: the averaging factor m must be at least 1");
  if (data.size() < needed)
    throw CalibrationError("Allan deviation at m = " + std::to_string(m) + " needs at least " +
                           std::to_string(needed) + " samples, the series has " +
                           std::to_string(data.size()));
  for (double v : data)
    if (!std::isfinite(v) || is_overload(v))
      throw CalibrationError("Allan deviation: the series holds a non-finite or overload value");
}

}  // namespace

double mean_of(std::span<const double> data) {
  double sum = 0;
  for (double v : data) sum += v;
  return data.empty() ? std::nan("") : sum / double(data.size());
}

double sample_std_dev_of(std::span<const double> data) {
  if (data.size() < 2) return std::nan("");
  const double m = mean_of(data);
  double sum = 0;
  for (double v : data) sum += (v - m) * (v - m);
  return std::sqrt(sum / double(data.size() - 1));
}

double allan_deviation(std::span<const double> data, double tau0_s, std::size_t m) {
  check_series(data, tau0_s, m, 2 * m);
  const std::size_t blocks = data.size() / m;
  std::vector<double> averages(blocks);
  for (std::size_t b = 0; b < blocks; ++b) averages[b] = mean_of(data.subspan(b * m, m));
  double sum = 0;
  for (std::size_t b = 0; b + 1 < blocks; ++b) sum += std::pow(averages[b + 1] - averages[b], 2);
  return std::sqrt(sum / (2.0 * double(blocks - 1)));
}

double overlapping_allan_deviation(std::span<const double> data, double tau0_s, std::size_t m) {
  check_series(data, tau0_s, m, 2 * m);
  // Phase x_i = tau0 * cumulative sum; sigma^2 = sum (x_{i+2m} - 2 x_{i+m} + x_i)^2 / (2 tau^2 (N -
  // 2m)).
  std::vector<double> phase(data.size() + 1, 0.0);
  for (std::size_t i = 0; i < data.size(); ++i) phase[i + 1] = phase[i] + data[i] * tau0_s;
  const std::size_t terms = phase.size() - 2 * m;
  double sum = 0;
  for (std::size_t i = 0; i < terms; ++i)
    sum += std::pow(phase[i + 2 * m] - 2 * phase[i + m] + phase[i], 2);
  const double tau = double(m) * tau0_s;
  return std::sqrt(sum / (2.0 * tau * tau * double(terms)));
}

std::vector<AllanPoint> overlapping_allan_curve(std::span<const double> data, double tau0_s) {
  std::vector<AllanPoint> curve;
  for (std::size_t m = 1; 2 * m <= data.size(); m *= 2)
    curve.push_back({double(m) * tau0_s, overlapping_allan_deviation(data, tau0_s, m),
                     data.size() + 1 - 2 * m});
  return curve;
}

double noise_density_from_rms(double rms, double integration_time_s) {
  if (!(integration_time_s > 0))
    throw CalibrationError("noise density: the integration time must be positive");
  return rms * std::sqrt(2.0 * integration_time_s);
}

double summed_sensors_snr_gain_db(std::size_t sensor_count) {
  if (sensor_count == 0) throw CalibrationError("SNR gain: at least one sensor");
  return 10.0 * std::log10(double(sensor_count));
}

double snr_gain_db(double signal_sum, double noise_sum, double signal_single, double noise_single) {
  return 20.0 * std::log10((signal_sum / noise_sum) / (signal_single / noise_single));
}

SnrGainEstimate measured_snr_gain(std::span<const double> sum_v, double sum_v_per_g,
                                  std::span<const double> single_v, double single_v_per_g,
                                  std::size_t elements, double confidence) {
  if (sum_v.size() < 3 || single_v.size() < 3)
    throw CalibrationError("SNR gain: at least 3 readings of the sum and of the element");
  if (!(sum_v_per_g != 0 && single_v_per_g != 0 && std::isfinite(sum_v_per_g) &&
        std::isfinite(single_v_per_g)))
    throw CalibrationError("SNR gain: both sensitivities must be finite and non-zero");
  SnrGainEstimate e;
  e.confidence = confidence;
  e.sum_readings = sum_v.size();
  e.single_readings = single_v.size();
  e.elements = elements;
  e.expected_db = summed_sensors_snr_gain_db(elements);
  e.sum_noise_g = sample_std_dev_of(sum_v) / std::fabs(sum_v_per_g);
  e.single_noise_g = sample_std_dev_of(single_v) / std::fabs(single_v_per_g);
  if (!(e.sum_noise_g > 0 && e.single_noise_g > 0))
    throw CalibrationError("SNR gain: a channel shows no noise (all readings equal)");
  const double ratio = std::pow(e.single_noise_g / e.sum_noise_g, 2);
  const double d1 = double(e.single_readings - 1), d2 = double(e.sum_readings - 1);
  const double alpha = 1 - confidence;
  e.gain_db = 10 * std::log10(ratio);
  e.low_db = 10 * std::log10(ratio / f_quantile(1 - alpha / 2, d1, d2));
  e.high_db = 10 * std::log10(ratio / f_quantile(alpha / 2, d1, d2));
  e.expected_inside = e.low_db <= e.expected_db && e.expected_db <= e.high_db;
  return e;
}

}  // namespace calbench::calibration
