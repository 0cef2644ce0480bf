#include "calbench/calibration/noise.hpp"

#include <cmath>
#include <string>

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

}  // namespace calbench::calibration
