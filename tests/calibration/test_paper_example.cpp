#include <gtest/gtest.h>

#include <fstream>
#include <sstream>

#include "calbench/calibration/calibrate.hpp"
#include "calbench/calibration/paper_example.hpp"
#include "calbench/calibration/readings_csv.hpp"

namespace calbench::calibration {
namespace {

const std::string shipped =
    std::string(CALBENCH_SOURCE_DIR) + "/calibration/data/paper-example.csv";

TEST(PaperExample, ShippedFileIsExactlyWhatTheGeneratorWrites) {
  std::ifstream in(shipped, std::ios::binary);
  ASSERT_TRUE(in) << shipped;
  std::stringstream text;
  text << in.rdbuf();
  EXPECT_EQ(text.str(), make_paper_example_csv()) << "regenerate with build/bin/make-paper-example";
}

TEST(PaperExample, ReproducesThePaperTablesAndTheBetterModelsFindTheTruth) {
  const auto positions = group_positions(read_readings_csv(shipped));
  const CalibrationResult r = calibrate(positions, Method::all);
  const SensorModel truth = paper_example_sensor();
  const double table1_v[] = {8.58, 8.47, 8.65};
  const double table2_v_per_g[] = {1.58, 1.62, 1.66};
  for (int c = 0; c < 3; ++c) {
    const AxisCalibration& a = *r.axes[c];
    // Tables 1 and 2 to the paper's two decimals.
    EXPECT_NEAR(a.paper->additive_v, table1_v[c], 0.005);
    EXPECT_NEAR(a.paper->multiplicative_v_per_g, table2_v_per_g[c], 0.005);
    // The tumble fit separates the offset from K2 (paper additive - true offset = K1 K2 / 2).
    const TumbleFit& t = *a.tumble;
    EXPECT_NEAR(t.bias_v, truth.channel[c].offset_v, 4 * t.uncertainty.bias_v);
    EXPECT_NEAR(*t.k2_g_per_g2, truth.channel[c].k2_g_per_g2, 4 * *t.uncertainty.k2_g_per_g2);
    EXPECT_NEAR(t.scale_factor_v_per_g, truth.channel[c].sensitivity_v_per_g,
                4 * t.uncertainty.scale_factor_v_per_g);
    EXPECT_GT(std::fabs(a.paper->additive_v - truth.channel[c].offset_v), 4 * t.uncertainty.bias_v);
  }
  ASSERT_TRUE(r.matrix);
  for (int c = 0; c < 3; ++c)
    for (int k = 0; k < 3; ++k)
      EXPECT_NEAR(r.matrix->sensitivity_v_per_g[c][k],
                  truth.channel[c].sensitivity_v_per_g * truth.axis_direction[c][k], 2e-3);
  ASSERT_TRUE(r.norm);
  EXPECT_LT(r.norm->residual_rms_g, 1e-3);
}

}  // namespace
}  // namespace calbench::calibration
