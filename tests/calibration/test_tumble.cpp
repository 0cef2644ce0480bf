#include <gtest/gtest.h>

#include "calbench/calibration/tumble.hpp"
#include "synthetic.hpp"

namespace calbench::calibration {
namespace {

using testing::TumbleTruth;

TumbleTruth full_truth() {
  TumbleTruth t;
  t.k1_v_per_g = 1.58;
  t.k0_g = 5.43;
  t.k2_g_per_g2 = 0.0021;
  t.k3_g_per_g3 = -0.0013;
  t.d_p_rad = 0.0042;
  t.k_ip_g_per_g2 = 0.0007;
  return t;
}

void expect_relative(double expected, double actual, double tolerance) {
  EXPECT_NEAR(actual, expected, tolerance * std::fabs(expected)) << "expected " << expected;
}

TEST(TumbleFit, NoiseFreeEqualStepsRecoverEveryTermTo1e9) {
  const TumbleTruth truth = full_truth();
  const auto positions =
      group_positions(testing::tumble_readings(truth, testing::equal_steps_deg(36)));
  const TumbleFit fit = fit_tumble(positions, Axis::x);
  EXPECT_EQ(fit.positions, 36u);
  EXPECT_EQ(fit.harmonics_resolved, 3);
  expect_relative(truth.k1_v_per_g, fit.scale_factor_v_per_g, 1e-9);
  expect_relative(truth.k0_g, fit.bias_g, 1e-9);
  expect_relative(truth.k1_v_per_g * truth.k0_g, fit.bias_v, 1e-9);
  ASSERT_TRUE(fit.k2_g_per_g2 && fit.k3_g_per_g3 && fit.misalignment_p_rad &&
              fit.cross_coupling_ip_g_per_g2);
  expect_relative(truth.k2_g_per_g2, *fit.k2_g_per_g2, 1e-9);
  expect_relative(truth.k3_g_per_g3, *fit.k3_g_per_g3, 1e-9);
  expect_relative(truth.d_p_rad, *fit.misalignment_p_rad, 1e-9);
  expect_relative(truth.k_ip_g_per_g2, *fit.cross_coupling_ip_g_per_g2, 1e-9);
  EXPECT_FALSE(fit.misalignment_o_rad) << "a single-plane tumble cannot observe d_o";
  EXPECT_LT(fit.residual_rms_v, 1e-12);
}

TEST(TumbleFit, UnequalAnglesStillRecoverTheModel) {
  const TumbleTruth truth = full_truth();
  const std::vector<double> angles{3,   17,  40,  71,  95,  130, 151, 188,
                                   200, 233, 260, 290, 305, 333, 351};
  const auto positions = group_positions(testing::tumble_readings(truth, angles));
  const TumbleFit fit = fit_tumble(positions, Axis::x);
  expect_relative(truth.k1_v_per_g, fit.scale_factor_v_per_g, 1e-9);
  expect_relative(truth.k0_g, fit.bias_g, 1e-9);
  expect_relative(truth.k2_g_per_g2, *fit.k2_g_per_g2, 1e-8);
  expect_relative(truth.d_p_rad, *fit.misalignment_p_rad, 1e-8);
}

TEST(TumbleFit, SpecificForceColumnsGiveTheOutputAxisMisalignment) {
  TumbleTruth truth;
  truth.k1_v_per_g = 1.62;
  truth.k0_g = 0.05;
  truth.d_p_rad = 0.0042;
  truth.d_o_rad = 0.003;
  // Two tilted planes so that a_o varies and the output axis is observed.
  std::vector<Reading> readings;
  for (double tilt_deg : {-20.0, 25.0})
    for (double a : testing::equal_steps_deg(24)) {
      const double c = std::cos(testing::radians(tilt_deg));
      const Vector3 f{c * std::cos(testing::radians(a)), c * std::sin(testing::radians(a)),
                      std::sin(testing::radians(tilt_deg))};
      Reading r;
      r.axis_under_test = Axis::x;
      r.angle_deg = a;
      r.specific_force_g = f;
      r.output[0] = truth.output_v(f[0], f[1], f[2]);
      readings.push_back(r);
    }
  TumbleOptions options;
  options.harmonics = 1;  // the linear model: exact off the unit circle too
  const TumbleFit fit = fit_tumble(group_positions(readings), Axis::x, options);
  ASSERT_EQ(fit.pendulous_axis, Axis::y);
  ASSERT_TRUE(fit.misalignment_o_rad);
  expect_relative(truth.k1_v_per_g, fit.scale_factor_v_per_g, 1e-9);
  expect_relative(truth.k0_g, fit.bias_g, 1e-9);
  expect_relative(truth.d_o_rad, *fit.misalignment_o_rad, 1e-9);
  expect_relative(truth.d_p_rad, *fit.misalignment_p_rad, 1e-9);
  EXPECT_FALSE(fit.k2_g_per_g2);
  EXPECT_FALSE(fit.k3_g_per_g3);
}

TEST(TumbleFit, APlaneBetweenTwoSensorAxesKeepsTheHarmonicModelExact) {
  // The Z sweep of the paper sequence at index 45 deg: gravity swings through (x + y) / sqrt(2).
  TumbleTruth truth = full_truth();
  std::vector<Reading> readings;
  for (double a : testing::equal_steps_deg(36)) {
    const double c = std::cos(testing::radians(a)), s = std::sin(testing::radians(a));
    Reading r;
    r.axis_under_test = Axis::z;
    r.angle_deg = a;
    r.specific_force_g = Vector3{s * std::sqrt(0.5), s * std::sqrt(0.5), c};
    r.output[2] = truth.output_v(c, s);
    readings.push_back(r);
  }
  const TumbleFit fit = fit_tumble(group_positions(readings), Axis::z);
  EXPECT_FALSE(fit.pendulous_axis);
  ASSERT_TRUE(fit.pendulous_direction);
  EXPECT_NEAR((*fit.pendulous_direction)[0], std::sqrt(0.5), 1e-12);
  EXPECT_NEAR((*fit.pendulous_direction)[1], std::sqrt(0.5), 1e-12);
  expect_relative(truth.k1_v_per_g, fit.scale_factor_v_per_g, 1e-9);
  expect_relative(truth.k0_g, fit.bias_g, 1e-9);
  expect_relative(truth.k2_g_per_g2, *fit.k2_g_per_g2, 1e-9);
  expect_relative(truth.d_p_rad, *fit.misalignment_p_rad, 1e-9);
  EXPECT_FALSE(fit.misalignment_o_rad) << "a_o is zero up to rounding: d_o is not observable";
}

TEST(TumbleFit, TermsTheDataCannotDetermineAreNull) {
  const TumbleTruth truth = full_truth();
  // Six equal steps: harmonic 3 aliases onto the constant and harmonic 2 leaves 1 dof at most.
  const auto positions =
      group_positions(testing::tumble_readings(truth, testing::equal_steps_deg(6)));
  const TumbleFit fit = fit_tumble(positions, Axis::x);
  EXPECT_FALSE(fit.k3_g_per_g3) << "K3 must not be invented from 6 positions";
  EXPECT_LE(fit.harmonics_resolved, 2);
  EXPECT_GE(fit.degrees_of_freedom, 1u);
}

TEST(TumbleFit, KTwoBiasesThePaperAdditiveConstantButNotTheTumbleBias) {
  TumbleTruth truth;
  truth.k1_v_per_g = 1.58;
  truth.k0_g = 5.43;
  truth.k2_g_per_g2 = 0.01;
  const auto positions =
      group_positions(testing::tumble_readings(truth, testing::equal_steps_deg(36)));
  const TumbleFit fit = fit_tumble(positions, Axis::x);
  double mean = 0;
  for (const Position& p : positions) mean += p.channel[0].mean / double(positions.size());
  EXPECT_NEAR(mean - truth.k1_v_per_g * truth.k0_g, truth.k1_v_per_g * truth.k2_g_per_g2 / 2,
              1e-12);
  EXPECT_NEAR(fit.bias_v, truth.k1_v_per_g * truth.k0_g, 1e-9);
}

// The reported standard uncertainties must describe the scatter of repeated experiments.
TEST(TumbleFit, MonteCarloScatterMatchesReportedUncertaintyWithin20Percent) {
  const TumbleTruth truth = full_truth();
  const auto angles = testing::equal_steps_deg(36);
  constexpr int trials = 400;
  constexpr double noise_v = 1e-4;
  NormalSource noise(12345);
  std::vector<double> k1, k0, k2, dp;
  double reported_k1 = 0, reported_k0 = 0, reported_k2 = 0, reported_dp = 0;
  for (int t = 0; t < trials; ++t) {
    const auto positions =
        group_positions(testing::tumble_readings(truth, angles, noise_v, &noise));
    const TumbleFit fit = fit_tumble(positions, Axis::x);
    k1.push_back(fit.scale_factor_v_per_g);
    k0.push_back(fit.bias_g);
    k2.push_back(*fit.k2_g_per_g2);
    dp.push_back(*fit.misalignment_p_rad);
    reported_k1 += fit.uncertainty.scale_factor_v_per_g / trials;
    reported_k0 += fit.uncertainty.bias_g / trials;
    reported_k2 += *fit.uncertainty.k2_g_per_g2 / trials;
    reported_dp += *fit.uncertainty.misalignment_p_rad / trials;
  }
  using testing::scatter;
  EXPECT_NEAR(reported_k1 / scatter(k1), 1.0, 0.2);
  EXPECT_NEAR(reported_k0 / scatter(k0), 1.0, 0.2);
  EXPECT_NEAR(reported_k2 / scatter(k2), 1.0, 0.2);
  EXPECT_NEAR(reported_dp / scatter(dp), 1.0, 0.2);
  // With N equal steps and white noise: u(A1) = sigma sqrt(2/N), and K1 = A1 - 3 A3.
  EXPECT_NEAR(scatter(k1), noise_v * std::sqrt(2.0 / 36) * std::sqrt(10.0), 0.2 * scatter(k1));
}

TEST(TumbleFit, BadDataIsAnErrorThatNamesTheProblem) {
  const TumbleTruth truth = full_truth();
  const auto one_angle = group_positions(testing::tumble_readings(truth, {30, 30, 30, 30}));
  try {
    fit_tumble(one_angle, Axis::x);
    FAIL() << "one angle must not fit";
  } catch (const CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("one angle"), std::string::npos) << e.what();
  }
  const auto two = group_positions(testing::tumble_readings(truth, {0, 90}));
  EXPECT_THROW(fit_tumble(two, Axis::x), CalibrationError);
  const auto x_only = group_positions(testing::tumble_readings(truth, testing::equal_steps_deg(8)));
  try {
    fit_tumble(x_only, Axis::y);
    FAIL();
  } catch (const CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("axis Y"), std::string::npos) << e.what();
  }
}

TEST(TumbleFit, ApplyInvertsTheModel) {
  const TumbleTruth truth = full_truth();
  const auto positions =
      group_positions(testing::tumble_readings(truth, testing::equal_steps_deg(36)));
  const TumbleFit fit = fit_tumble(positions, Axis::x);
  for (double a : {-1.0, -0.3, 0.0, 0.5, 1.0}) {
    TumbleTruth on_axis = truth;
    on_axis.k_ip_g_per_g2 = 0;
    EXPECT_NEAR(apply_tumble(fit, on_axis.output_v(a, 0)), a, 1e-9);
  }
}

TEST(GroupPositions, RepeatedReadingsBecomeOnePositionWithStatistics) {
  std::vector<Reading> readings;
  for (double u : {1.0, 2.0, 3.0, 4.0}) {
    Reading r;
    r.axis_under_test = Axis::y;
    r.angle_deg = 10;
    r.output[1] = u;
    readings.push_back(r);
  }
  const auto positions = group_positions(readings);
  ASSERT_EQ(positions.size(), 1u);
  EXPECT_EQ(positions[0].channel[1].count, 4u);
  EXPECT_DOUBLE_EQ(positions[0].channel[1].mean, 2.5);
  EXPECT_NEAR(positions[0].channel[1].std_dev, std::sqrt(5.0 / 3.0), 1e-12);
  EXPECT_EQ(positions[0].channel[0].count, 0u);
}

TEST(GroupPositions, OverloadAndNanAreErrorsNamingTheLine) {
  Reading r;
  r.axis_under_test = Axis::x;
  r.angle_deg = 0;
  r.output[0] = 9.9e37;
  r.source_line = 17;
  try {
    group_positions(std::vector<Reading>{r});
    FAIL();
  } catch (const CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("line 17"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("overload"), std::string::npos);
  }
  r.output[0] = std::nan("");
  EXPECT_THROW(group_positions(std::vector<Reading>{r}), CalibrationError);
}

}  // namespace
}  // namespace calbench::calibration
