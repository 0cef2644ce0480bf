// calibrate() runs the norm fit first (its working memory then does not add to the other
// methods' results) but reports it where it always was: last.
#include <gtest/gtest.h>

#include "calbench/calibration/calibrate.hpp"
#include "calbench/calibration/paper_example.hpp"
#include "synthetic.hpp"

namespace calbench::calibration {
namespace {

std::vector<Position> one_plane_positions() {
  const SensorModel sensor = paper_multisensor();
  std::vector<Reading> readings;
  for (double a : testing::equal_steps_deg(36)) {
    Reading r;
    r.axis_under_test = Axis::x;
    r.angle_deg = a;
    r.specific_force_g = paper_example_force_g(Axis::x, a);
    for (Axis c : all_axes)
      r.output[index_of(c)] = sensor.noiseless_output_v(c, *r.specific_force_g);
    readings.push_back(r);
  }
  return group_positions(readings);
}

TEST(CalibrateOrder, NormFailureIsListedLastAfterTheMatrixModel) {
  const auto positions = one_plane_positions();
  const CalibrationResult all = calibrate(positions, Method::all);
  ASSERT_TRUE(all.axes[0] && all.axes[0]->tumble);
  ASSERT_EQ(all.not_computed.size(), 2u);
  EXPECT_EQ(all.not_computed[0].what, "matrix");
  EXPECT_EQ(all.not_computed[1].what, "norm");
  try {
    fit_norm(positions);
    FAIL() << "one plane determines no norm model";
  } catch (const CalibrationError& e) {
    EXPECT_EQ(all.not_computed[1].reason, e.what());
  }
  EXPECT_THROW(calibrate(positions, Method::norm), CalibrationError);
}

TEST(CalibrateOrder, NormResultIsTheNormFit) {
  const auto positions =
      group_positions(testing::three_plane_readings(testing::k2_sensor(), 1e-4, 1, 21));
  const CalibrationResult all = calibrate(positions, Method::all);
  ASSERT_TRUE(all.norm && all.matrix && all.matrix_extended);
  EXPECT_TRUE(all.not_computed.empty());
  const NormFit alone = fit_norm(positions);
  EXPECT_EQ(all.norm->iterations, alone.iterations);
  EXPECT_EQ(all.norm->residual_rms_g, alone.residual_rms_g);
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(all.norm->scale_per_g[c], alone.scale_per_g[c]);
    EXPECT_EQ(all.norm->bias[c], alone.bias[c]);
  }
}

}  // namespace
}  // namespace calbench::calibration
