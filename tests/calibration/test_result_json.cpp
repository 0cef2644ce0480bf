#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include <sstream>
#include "calbench/calibration/paper_example.hpp"
#include "calbench/calibration/readings_csv.hpp"
#include "calbench/calibration/result_json.hpp"

namespace calbench::calibration {
namespace {

CalibrationResult example_result() {
  std::istringstream in(make_paper_example_csv());
  const auto positions = group_positions(parse_readings_csv(in, "example"));
  return calibrate(positions, Method::all);
}

TEST(CalibrationJson, HasExactlyTheDocumentedKeys) {
  const nlohmann::json j = to_json(example_result());
  EXPECT_EQ(j["schema"], "calbench.calibration/1");
  for (const char* axis : {"X", "Y", "Z"}) {
    const auto& a = j["axes"][axis];
    EXPECT_EQ(a["positions"], 36);
    EXPECT_EQ(a["readings"], 180);
    for (const char* k : {"additive_v", "multiplicative_v_per_g"})
      EXPECT_TRUE(a["paper"][k].is_number()) << k;
    for (const char* k : {"scale_factor_v_per_g", "bias_g", "bias_v", "k2_g_per_g2", "k3_g_per_g3",
                          "misalignment_p_rad", "cross_coupling_ip_g_per_g2", "residual_rms_v"})
      EXPECT_TRUE(a["tumble"][k].is_number()) << axis << " " << k;
    for (const char* k : {"scale_factor_v_per_g", "bias_g", "bias_v", "k2_g_per_g2", "k3_g_per_g3",
                          "misalignment_p_rad"})
      EXPECT_TRUE(a["tumble"]["uncertainty"][k].is_number()) << axis << " " << k;
  }
  EXPECT_EQ(j["matrix"]["offset_v"].size(), 3u);
  EXPECT_EQ(j["matrix"]["sensitivity_v_per_g"][2].size(), 3u);
  EXPECT_TRUE(j["matrix"]["residual_rms_g"].is_number());
  EXPECT_EQ(j["matrix"]["uncertainty"]["sensitivity_v_per_g"][1].size(), 3u);
  EXPECT_EQ(j["norm"]["bias"].size(), 3u);
  EXPECT_EQ(j["norm"]["scale_per_g"].size(), 3u);
  for (const char* k : {"yz", "zy", "zx"})
    EXPECT_TRUE(j["norm"]["misalignment_rad"][k].is_number());
  EXPECT_TRUE(j["norm"]["iterations"].is_number_integer());
  EXPECT_FALSE(j.contains("not_computed"));
}

TEST(CalibrationJson, RoundTripsWhatApplyNeeds) {
  const CalibrationResult original = example_result();
  const CalibrationResult back = calibration_from_json(to_json(original));
  for (int c = 0; c < 3; ++c) {
    EXPECT_DOUBLE_EQ(back.axes[c]->paper->additive_v, original.axes[c]->paper->additive_v);
    EXPECT_DOUBLE_EQ(back.axes[c]->tumble->scale_factor_v_per_g,
                     original.axes[c]->tumble->scale_factor_v_per_g);
    EXPECT_DOUBLE_EQ(*back.axes[c]->tumble->k2_g_per_g2, *original.axes[c]->tumble->k2_g_per_g2);
    EXPECT_DOUBLE_EQ(back.matrix->offset_v[c], original.matrix->offset_v[c]);
    EXPECT_DOUBLE_EQ(back.norm->scale_per_g[c], original.norm->scale_per_g[c]);
  }
  nlohmann::json bad = to_json(original);
  bad["schema"] = "something/else";
  EXPECT_THROW(calibration_from_json(bad), std::runtime_error);
  bad = to_json(original);
  bad["matrix"].erase("offset_v");
  try {
    calibration_from_json(bad);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/matrix/offset_v"), std::string::npos) << e.what();
  }
}

TEST(Calibrate, AllListsWhatCouldNotRunAndNamedMethodsThrow) {
  // One axis, one plane: paper and tumble apply; matrix cannot (one plane), norm has no data.
  std::string csv = "axis,angle_deg,u_x,u_y,u_z,f_x_g,f_y_g,f_z_g\n";
  std::istringstream in(make_paper_example_csv());
  std::string line;
  std::getline(in, line);
  while (std::getline(in, line))
    if (line[0] == 'X') csv += line + "\n";
  std::istringstream x_only(csv);
  const auto positions = group_positions(parse_readings_csv(x_only, "x-only"));
  const CalibrationResult all = calibrate(positions, Method::all);
  EXPECT_TRUE(all.axes[0] && all.axes[0]->paper && all.axes[0]->tumble);
  EXPECT_FALSE(all.axes[1]);
  EXPECT_FALSE(all.matrix);
  ASSERT_FALSE(all.not_computed.empty());
  EXPECT_EQ(all.not_computed[0].what, "matrix");
  EXPECT_THROW(calibrate(positions, Method::matrix), CalibrationError);
  EXPECT_NO_THROW(calibrate(positions, Method::tumble));
}

}  // namespace
}  // namespace calbench::calibration
