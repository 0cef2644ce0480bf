#include "calbench/calibration/sensor_model.hpp"

#include <cmath>
#include <numbers>

namespace calbench::calibration {

namespace {

double bandwidth_root(double integration_time_s) {
  return integration_time_s > 0 ? std::sqrt(1.0 / (2.0 * integration_time_s)) : 0.0;
}

}  // namespace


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
  if (multisensor) return multisensor->sum_noise_v(c, m.sensitivity_v_per_g, integration_time_s);
  if (integration_time_s <= 0) return 0;
  const double bandwidth_hz = 1.0 / (2.0 * integration_time_s);
  return m.noise_density_g_per_sqrt_hz * std::sqrt(bandwidth_hz) * m.sensitivity_v_per_g;
}

double SensorModel::sample_v(Axis c, const Vector3& f_g, double integration_time_s,
                             NormalSource& noise) const {
  const double clean = noiseless_output_v(c, f_g);
  if (!multisensor) return clean + reading_noise_v(c, integration_time_s) * noise.next();
  const int i = index_of(c);
  const double root_b = bandwidth_root(integration_time_s);
  double sensitivity = 0, summed = 0;
  for (const auto& e : multisensor->elements) {
    sensitivity += e[i].sensitivity_v_per_g;
    summed += e[i].sensitivity_v_per_g * e[i].noise_density_g_per_sqrt_hz * root_b * noise.next();
  }
  summed += sensitivity * multisensor->common_noise_density_g_per_sqrt_hz[i] * root_b * noise.next();
  return clean + (sensitivity != 0 ? channel[i].sensitivity_v_per_g / sensitivity * summed : 0.0);
}

double SensorModel::reference_sample_v(Axis c, const Vector3& f_g, double integration_time_s,
                                       NormalSource& noise) const {
  if (!multisensor || multisensor->elements.empty())
    throw CalibrationError("a reference channel needs a multisensor of at least one element");
  const int i = index_of(c);
  const ElementChannel& e = multisensor->elements.at(multisensor->reference_element)[i];
  const ChannelModel& m = channel[i];
  const double a = sensed_g(c, f_g);
  const double root_b = bandwidth_root(integration_time_s);
  const double n = e.noise_density_g_per_sqrt_hz * root_b * noise.next() +
                   multisensor->common_noise_density_g_per_sqrt_hz[i] * root_b * noise.next();
  return multisensor->reference_gain *
         (e.offset_v +
          e.sensitivity_v_per_g * (a + m.k2_g_per_g2 * a * a + m.k3_g_per_g3 * a * a * a + n));
}

SensorModel paper_multisensor() {
  constexpr double parallel_gain = 3.0;  // sqrt(9 sensors)
  SensorModel s;
  s.channel[0] = {8.58, 1.58, 0, 0, 150e-6 / parallel_gain};
  s.channel[1] = {8.47, 1.62, 0, 0, 150e-6 / parallel_gain};
  s.channel[2] = {8.65, 1.66, 0, 0, 300e-6 / parallel_gain};
  return s;
}

double Multisensor::sum_noise_v(Axis c, double k1_v_per_g, double integration_time_s) const {
  const int i = index_of(c);
  double sensitivity = 0, variance = 0;
  for (const auto& e : elements) {
    sensitivity += e[i].sensitivity_v_per_g;
    variance += std::pow(e[i].sensitivity_v_per_g * e[i].noise_density_g_per_sqrt_hz, 2);
  }
  if (elements.empty() || sensitivity == 0) return 0;
  const double common = sensitivity * common_noise_density_g_per_sqrt_hz[i];
  const double gain = k1_v_per_g / sensitivity;  // the amplifier's
  return std::fabs(gain) * std::sqrt(variance + common * common) * bandwidth_root(integration_time_s);
}

double Multisensor::reference_noise_v(Axis c, double integration_time_s) const {
  if (elements.empty()) return 0;
  const int i = index_of(c);
  const ElementChannel& e = elements.at(reference_element)[i];
  return std::fabs(reference_gain * e.sensitivity_v_per_g) *
         std::hypot(e.noise_density_g_per_sqrt_hz, common_noise_density_g_per_sqrt_hz[i]) *
         bandwidth_root(integration_time_s);
}

double Multisensor::expected_snr_gain_db(Axis c) const {
  const int i = index_of(c);
  double sensitivity = 0, variance = 0;
  for (const auto& e : elements) {
    sensitivity += e[i].sensitivity_v_per_g;
    variance += std::pow(e[i].sensitivity_v_per_g * e[i].noise_density_g_per_sqrt_hz, 2);
  }
  const double common = common_noise_density_g_per_sqrt_hz[i];
  const double sum_g2 = variance / (sensitivity * sensitivity) + common * common;
  const ElementChannel& r = elements.at(reference_element)[i];
  const double single_g2 = r.noise_density_g_per_sqrt_hz * r.noise_density_g_per_sqrt_hz + common * common;
  return 10 * std::log10(single_g2 / sum_g2);
}

Multisensor adxl335_multisensor(std::size_t count, std::uint64_t seed, double sensitivity_spread,
                                double offset_spread) {
  Multisensor m;
  std::mt19937_64 engine(seed * 0x9E3779B97F4A7C15ULL + 77);
  // 53 bits into [-1, 1): reproducible with any standard library.
  const auto symmetric = [&] { return double(engine() >> 11) * 0x1.0p-52 - 1.0; };
  constexpr double noise[3] = {150e-6, 150e-6, 300e-6};
  constexpr double offset_tolerance_v[3] = {0.15, 0.15, 0.3};
  for (std::size_t k = 0; k < count; ++k) {
    std::array<ElementChannel, 3> e{};
    for (int c = 0; c < 3; ++c) {
      e[c].sensitivity_v_per_g = 0.3 * (1 + sensitivity_spread * symmetric());
      e[c].offset_v = 1.5 + offset_spread * offset_tolerance_v[c] * symmetric();
      e[c].noise_density_g_per_sqrt_hz = noise[c];
    }
    m.elements.push_back(e);
  }
  return m;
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
