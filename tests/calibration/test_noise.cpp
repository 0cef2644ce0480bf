#include <gtest/gtest.h>

#include "calbench/calibration/noise.hpp"
#include "calbench/calibration/sensor_model.hpp"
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

}  // namespace
}  // namespace calbench::calibration
