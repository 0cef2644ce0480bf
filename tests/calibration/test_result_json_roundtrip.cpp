// Issue 8: what `calbench calibrate` prints must survive the calibration JSON, which is what
// `calbench run` and the report read: the methods that were not computed and why, and the mark
// of a partial run.
#include <gtest/gtest.h>

#include <cmath>
#include <nlohmann/json.hpp>

#include "calbench/calibration/result_json.hpp"
#include "synthetic.hpp"

namespace calbench::calibration {
namespace {

// Unequal steps: the tumble fit runs, the paper's method cannot (it needs equal steps).
CalibrationResult result_with_a_method_not_computed() {
  std::vector<double> angles;
  for (int k = 0; k < 20; ++k) angles.push_back(17.0 * k + (k % 3));
  const auto readings = testing::tumble_readings(testing::TumbleTruth{}, angles);
  return calibrate(group_positions(readings), Method::all);
}

TEST(CalibrationJsonRoundTrip, NotComputedSurvivesTheJson) {
  const CalibrationResult original = result_with_a_method_not_computed();
  ASSERT_EQ(original.not_computed.size(), 1u);
  EXPECT_EQ(original.not_computed[0].what, "paper X");
  const nlohmann::json j = to_json(original);
  const CalibrationResult back = calibration_from_json(j);
  ASSERT_EQ(back.not_computed.size(), 1u);
  EXPECT_EQ(back.not_computed[0].what, "paper X");
  EXPECT_EQ(back.not_computed[0].reason, original.not_computed[0].reason);
  EXPECT_FALSE(back.not_computed[0].reason.empty());
  EXPECT_EQ(to_json(back)["not_computed"], j["not_computed"]);
  EXPECT_FALSE(back.partial);
}

TEST(CalibrationJsonRoundTrip, PartialRunIsMarkedAndSurvivesTheJson) {
  CalibrationResult original = result_with_a_method_not_computed();
  original.partial = PartialRun{31, 36};
  const nlohmann::json j = to_json(original);
  EXPECT_EQ(j.at("partial"), true);
  EXPECT_EQ(j.at("positions_used"), 31);
  EXPECT_EQ(j.at("positions_planned"), 36);
  const CalibrationResult back = calibration_from_json(j);
  ASSERT_TRUE(back.partial);
  EXPECT_EQ(back.partial->positions_used, 31u);
  EXPECT_EQ(back.partial->positions_planned, 36u);
  // A complete run has none of the three keys.
  original.partial.reset();
  EXPECT_FALSE(to_json(original).contains("partial"));
  EXPECT_FALSE(to_json(original).contains("positions_used"));
}

TEST(CalibrationJsonRoundTrip, MalformedNotComputedOrPartialNamesTheKey) {
  nlohmann::json j = to_json(result_with_a_method_not_computed());
  j["not_computed"][0].erase("reason");
  try {
    calibration_from_json(j);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("/not_computed/0/reason"), std::string::npos) << e.what();
  }
  j = to_json(result_with_a_method_not_computed());
  j["partial"] = true;
  try {
    calibration_from_json(j);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("positions_used"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace calbench::calibration
