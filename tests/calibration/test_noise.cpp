#include <gtest/gtest.h>

#include "calbench/calibration/noise.hpp"
#include "calbench/calibration/sensor_model.hpp"
#include "calbench/calibration/statistics.hpp"
#include "calbench/calibration/types.hpp"

namespace calbench::calibration {
namespace {

const std::vector<double> nbs14{892, 809, 823, 798, 671, 644, 883, 903, 677};

TEST(Allan, NbsTestVector) {
  EXPECT_NEAR(allan_deviation(nbs14, 1.0, 1), 91.22945, 1e-5);
  EXPECT_NEAR(allan_deviation(nbs14, 1.0, 2), 115.8082, 1e-4);
  EXPECT_NEAR(overlapping_allan_deviation(nbs14, 1.0, 2), 85.95287, 1e-5);
  EXPECT_NEAR(overlapping_allan_deviation(nbs14, 1.0, 1), 91.22945, 1e-5);
}

TEST(Allan, WhiteNoiseFallsAsOneOverSqrtTau) {
  NormalSource n(1);
  std::vector<double> data(4096);
  for (double& v : data) v = n.next();
  const auto curve = overlapping_allan_curve(data, 0.1);
  ASSERT_GE(curve.size(), 10u);
  EXPECT_NEAR(curve[0].deviation, 1.0, 0.05);
  EXPECT_NEAR(curve[4].deviation, 1.0 / 4.0, 0.03);  // m = 16
  EXPECT_DOUBLE_EQ(curve[4].tau_s, 1.6);
}

TEST(Allan, TooShortASeriesIsAnError) {
  EXPECT_THROW(allan_deviation(std::vector<double>{1.0}, 1.0, 1), CalibrationError);
  EXPECT_THROW(overlapping_allan_deviation(nbs14, 1.0, 5), CalibrationError);
  EXPECT_THROW(allan_deviation(std::vector<double>{1.0, 9.9e37}, 1.0, 1), CalibrationError);
}

TEST(NoiseDensity, FromRmsAndIntegrationTime) {
  // ADXL335 X: 150 ug/sqrt(Hz); NPLC 10 at 50 Hz integrates 0.2 s: bandwidth 2.5 Hz.
  const double rms_g = 150e-6 * std::sqrt(2.5);
  EXPECT_NEAR(noise_density_from_rms(rms_g, 0.2), 150e-6, 1e-12);
  EXPECT_THROW(noise_density_from_rms(1.0, 0.0), CalibrationError);
  // The sensor model's reading noise is the inverse of the same relation.
  const SensorModel s = paper_multisensor();
  EXPECT_NEAR(noise_density_from_rms(s.reading_noise_v(Axis::x, 0.2), 0.2) /
                  s.channel[0].sensitivity_v_per_g,
              50e-6, 1e-12);
}

TEST(SnrGain, NineSummedSensorsGain954Decibels) {
  EXPECT_NEAR(summed_sensors_snr_gain_db(9), 9.5424, 1e-4);
  EXPECT_NEAR(summed_sensors_snr_gain_db(4), 6.0206, 1e-4);
  // The paper's illustration: four sources, 2 V and 2 mV each, sum 8 V and 4 mV.
  EXPECT_NEAR(snr_gain_db(8.0, 4e-3, 2.0, 2e-3), 6.0206, 1e-4);
}

TEST(SnrGain, FQuantilesMatchTheTables) {
  // NIST/SEMATECH e-Handbook 1.3.6.7.3 (upper critical values of F).
  EXPECT_NEAR(f_quantile(0.95, 5, 20), 2.711, 1e-3);
  EXPECT_NEAR(f_quantile(0.975, 10, 10), 3.717, 1e-3);
  EXPECT_NEAR(f_quantile(0.025, 10, 10), 1 / 3.717, 1e-4);  // F_p(a, b) = 1 / F_{1-p}(b, a)
  EXPECT_NEAR(f_cdf(f_quantile(0.3, 7, 13), 7, 13), 0.3, 1e-9);
}

TEST(SnrGain, MeasuredGainOfIndependentElementsCoversTenLogNAt95Percent) {
  // Nine equal, independent elements: the sum's input-referred noise is the element's / 3.
  // Over 400 simulated dwells of 60 readings each, the interval holds 10 log10(9) in 95 % of
  // them (binomial: +/- 2.2 % at 2 sigma).
  NormalSource noise(11);
  const double k_sum = 1.58, k_single = 0.3, n_single_g = 150e-6 * 5, n_sum_g = n_single_g / 3;
  int covered = 0;
  double width_db = 0;
  constexpr int dwells = 400;
  for (int d = 0; d < dwells; ++d) {
    std::vector<double> sum(60), single(60);
    for (double& v : sum) v = 8.58 + k_sum * n_sum_g * noise.next();
    for (double& v : single) v = 1.5 + k_single * n_single_g * noise.next();
    const SnrGainEstimate e = measured_snr_gain(sum, k_sum, single, k_single, 9);
    covered += e.expected_inside;
    width_db += (e.high_db - e.low_db) / dwells;
    EXPECT_DOUBLE_EQ(e.expected_db, 10 * std::log10(9.0));
  }
  EXPECT_NEAR(covered / double(dwells), 0.95, 0.022) << covered;
  // 2 x 1.96 x 10 log10(e) sqrt(2/59 + 2/59): the F interval's width for 60 + 60 readings.
  EXPECT_NEAR(width_db, 2 * 1.96 * 4.343 * std::sqrt(4.0 / 59), 0.3);
  EXPECT_THROW(measured_snr_gain(std::vector<double>{1, 2}, 1, std::vector<double>{1, 2, 3}, 1, 9),
               CalibrationError);
  EXPECT_THROW(measured_snr_gain(std::vector<double>{1, 1, 1}, 1, std::vector<double>{1, 2, 3}, 1, 9),
               CalibrationError);
}

TEST(Multisensor, Adxl335ElementsAndTheirSummedNoise) {
  const Multisensor m = adxl335_multisensor(9, 3);
  ASSERT_EQ(m.elements.size(), 9u);
  for (const auto& e : m.elements) {
    EXPECT_NEAR(e[0].sensitivity_v_per_g, 0.3, 0.03 + 1e-12);  // 270..330 mV/g
    EXPECT_NEAR(e[2].offset_v, 1.5, 0.3 + 1e-12);
    EXPECT_DOUBLE_EQ(e[1].noise_density_g_per_sqrt_hz, 150e-6);
    EXPECT_DOUBLE_EQ(e[2].noise_density_g_per_sqrt_hz, 300e-6);
  }
  EXPECT_NE(m.elements[0][0].sensitivity_v_per_g, m.elements[1][0].sensitivity_v_per_g);
  // Unequal sensitivities lose a little: (sum s)^2 / sum s^2 <= N.
  EXPECT_LT(m.expected_snr_gain_db(Axis::x), 10 * std::log10(9.0));
  EXPECT_GT(m.expected_snr_gain_db(Axis::x), 10 * std::log10(9.0) - 0.05);
  // Equal elements: exactly n / sqrt(9) at the input of the summed output.
  Multisensor equal = adxl335_multisensor(9, 3, 0, 0);
  EXPECT_NEAR(equal.expected_snr_gain_db(Axis::z), 10 * std::log10(9.0), 1e-12);
  EXPECT_NEAR(equal.sum_noise_v(Axis::z, 1.66, 0.2) / 1.66, 300e-6 / 3 * std::sqrt(2.5), 1e-15);
  EXPECT_NEAR(equal.reference_noise_v(Axis::z, 0.2), 0.3 * 300e-6 * std::sqrt(2.5), 1e-15);
  // A common noise is not averaged out: with it as large as an element's, the gain is < 3 dB.
  equal.common_noise_density_g_per_sqrt_hz = {150e-6, 150e-6, 300e-6};
  EXPECT_NEAR(equal.expected_snr_gain_db(Axis::x), 10 * std::log10(2.0 / (1.0 / 9 + 1)), 1e-12);
}

}  // namespace
}  // namespace calbench::calibration
