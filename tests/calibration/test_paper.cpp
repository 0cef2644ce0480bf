#include <gtest/gtest.h>

#include <algorithm>

#include "calbench/calibration/paper.hpp"
#include "synthetic.hpp"

namespace calbench::calibration {
namespace {

TEST(PaperMethod, AdditiveIsTheMeanAndMultiplicativeHalfThePeakToPeakExactly) {
  NormalSource noise(7);
  testing::TumbleTruth truth;
  truth.k1_v_per_g = 1.58;
  truth.k0_g = 8.58 / 1.58;
  truth.k2_g_per_g2 = 0.003;
  const auto readings = testing::tumble_readings(truth, testing::equal_steps_deg(36), 2e-4, &noise);
  const auto positions = group_positions(readings);
  double sum = 0, lo = 1e9, hi = -1e9;
  for (const Reading& r : readings) {
    sum += *r.output[0];
    lo = std::min(lo, *r.output[0]);
    hi = std::max(hi, *r.output[0]);
  }
  const PaperConstants c = fit_paper(positions, Axis::x);
  EXPECT_DOUBLE_EQ(c.additive_v, sum / 36.0);
  EXPECT_DOUBLE_EQ(c.multiplicative_v_per_g, (hi - lo) / 2.0);
  EXPECT_NEAR(apply_paper(c, c.additive_v + c.multiplicative_v_per_g), 1.0, 1e-12);
  EXPECT_NEAR(apply_paper(c, c.additive_v), 0.0, 1e-12);
}

TEST(PaperMethod, ComputesOnThePerPositionMeans) {
  std::vector<Reading> readings;
  for (double a : testing::equal_steps_deg(4))
    for (double offset : {-0.01, 0.03}) {
      Reading r;
      r.axis_under_test = Axis::z;
      r.angle_deg = a;
      r.output[2] = 8.65 + 1.66 * std::cos(testing::radians(a)) + offset;
      readings.push_back(r);
    }
  const PaperConstants c = fit_paper(group_positions(readings), Axis::z);
  EXPECT_NEAR(c.additive_v, 8.65 + 0.01, 1e-12);
  EXPECT_NEAR(c.multiplicative_v_per_g, 1.66, 1e-12);
}

TEST(PaperMethod, UnequalSpacingIsRefused) {
  testing::TumbleTruth truth;
  const auto positions =
      group_positions(testing::tumble_readings(truth, {0, 10, 20, 90, 180, 270}));
  try {
    fit_paper(positions, Axis::x);
    FAIL();
  } catch (const CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("not equally spaced"), std::string::npos) << e.what();
  }
}

TEST(PaperMethod, TenDegreeStepsStartedOffPeakMissTheTruePeak) {
  // The paper's weakness: with the peak between two positions, c reads low by 1 - cos(5 deg).
  testing::TumbleTruth truth;
  truth.k1_v_per_g = 1.62;
  const auto positions =
      group_positions(testing::tumble_readings(truth, testing::equal_steps_deg(36, 5.0)));
  const PaperConstants c = fit_paper(positions, Axis::x);
  EXPECT_NEAR(c.multiplicative_v_per_g / truth.k1_v_per_g, std::cos(testing::radians(5)), 1e-12);
}

}  // namespace
}  // namespace calbench::calibration
