// to_json_text: the text of to_json(..).dump(), byte for byte, with the tumbles' residuals
// written as text instead of as a tree.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>

#include "calbench/calibration/paper_example.hpp"
#include "calbench/calibration/readings_csv.hpp"
#include "calbench/calibration/result_json.hpp"

namespace calbench::calibration {
namespace {

using nlohmann::json;

// The paper example calibrated by every method (computed once, for every test).
CalibrationResult example_result() {
  static const CalibrationResult result = [] {
    std::istringstream in(make_paper_example_csv());
    return calibrate(group_positions(parse_readings_csv(in, "example")), Method::all);
  }();
  return result;
}

// The example with `positions` residual entries per tumble instead of 36, of every magnitude
// and sign and different on each axis (made, not calibrated: a calibration of that many
// positions is slow for a unit test).
CalibrationResult large_result(std::size_t positions) {
  CalibrationResult result = example_result();
  std::uint64_t state = 20261215;
  const auto uniform = [&] {  // 0..1, splitmix64
    std::uint64_t z = (state += 0x9e3779b97f4a7c15u);
    z = (z ^ (z >> 30)) * 0xbf58476d1ce4e5b9u;
    z = (z ^ (z >> 27)) * 0x94d049bb133111ebu;
    return double((z ^ (z >> 31)) >> 11) / 9007199254740992.0;
  };
  for (auto& axis : result.axes) {
    TumbleFit& t = *axis->tumble;
    t.angle_deg.clear();
    t.output_v.clear();
    t.residual_v.clear();
    for (std::size_t i = 0; i < positions; ++i) {
      t.angle_deg.push_back(360.0 * double(i) / double(positions));
      t.output_v.push_back(t.bias_v + t.scale_factor_v_per_g * (2 * uniform() - 1));
      t.residual_v.push_back((uniform() - 0.5) * std::pow(10.0, -12 * uniform()));
    }
  }
  return result;
}

// What the daemon's text must be: the tree, the members set on it, dumped.
std::string dumped(const CalibrationResult& result, const json& members = json::object()) {
  json j = to_json(result);
  for (const auto& [key, value] : members.items()) j[key] = value;
  return j.dump();
}

// The first byte where two texts differ, with some context, for a readable failure.
std::string first_difference(const std::string& a, const std::string& b) {
  std::size_t i = 0;
  while (i < a.size() && i < b.size() && a[i] == b[i]) ++i;
  const std::size_t from = i < 40 ? 0 : i - 40;
  return "byte " + std::to_string(i) + ": ..." + a.substr(from, 80) + "... vs ..." +
         b.substr(from, 80) + "...";
}

#define EXPECT_SAME_TEXT(got, expected)                                  \
  do {                                                                   \
    const std::string got_ = (got), expected_ = (expected);              \
    EXPECT_EQ(got_.size(), expected_.size());                            \
    EXPECT_TRUE(got_ == expected_) << first_difference(got_, expected_); \
  } while (false)

TEST(CalibrationJsonText, IsTheDumpOfTheTreeForThePaperExample) {
  const CalibrationResult result = example_result();
  for (const auto& axis : result.axes) ASSERT_TRUE(axis && axis->tumble && axis->budget);
  EXPECT_SAME_TEXT(to_json_text(result), dumped(result));
}

TEST(CalibrationJsonText, IsTheDumpOfTheTreeForALargeThreeAxisCalibration) {
  const CalibrationResult result = large_result(1080);
  for (const auto& axis : result.axes) {
    ASSERT_TRUE(axis && axis->tumble);
    ASSERT_EQ(axis->tumble->residual_v.size(), 1080u);
  }
  const std::string text = to_json_text(result);
  EXPECT_SAME_TEXT(text, dumped(result));
  EXPECT_GT(text.size(), 250000u);
  EXPECT_LT(text.capacity(), text.size() + text.size() / 100);  // allocated at its size

  // Each axis's residuals in its own place: a splice that put one axis's text where another's
  // placeholder stood would still make valid JSON of the same size.
  const json back = json::parse(text);
  for (const auto& axis : result.axes) {
    const json& r = back["axes"][std::string(1, name_of(axis->axis))]["tumble"]["residuals"];
    ASSERT_EQ(r.size(), 1080u);
    for (std::size_t i : {std::size_t{0}, std::size_t{517}, std::size_t{1079}}) {
      EXPECT_EQ(r[i]["angle_deg"].get<double>(), axis->tumble->angle_deg[i]);
      EXPECT_EQ(r[i]["output_v"].get<double>(), axis->tumble->output_v[i]);
      EXPECT_EQ(r[i]["residual_v"].get<double>(), axis->tumble->residual_v[i]);
    }
  }
}

TEST(CalibrationJsonText, WritesNaNAndInfinityAsNullAsDumpDoes) {
  CalibrationResult result = example_result();
  result.axes[0]->tumble->residual_v[3] = std::numeric_limits<double>::quiet_NaN();
  result.axes[1]->tumble->output_v[0] = std::numeric_limits<double>::infinity();
  result.axes[2]->tumble->angle_deg[35] = -std::numeric_limits<double>::infinity();
  result.axes[2]->tumble->residual_v[7] = 0.0;  // integral: "0.0", not "0"
  result.axes[2]->tumble->residual_v[8] = -0.0;
  result.axes[2]->tumble->residual_v[9] = 1e-300;
  const std::string text = to_json_text(result);
  EXPECT_SAME_TEXT(text, dumped(result));
  EXPECT_NE(text.find("\"residual_v\":null"), std::string::npos);
  EXPECT_NE(text.find("{\"angle_deg\":null,"), std::string::npos);
  EXPECT_NE(text.find("\"residual_v\":-0.0}"), std::string::npos);
}

TEST(CalibrationJsonText, AddsTheTopLevelMembersAsTheTreeWould) {
  const CalibrationResult result = example_result();
  const json partial{{"partial", true}, {"positions_used", 61}, {"positions_planned", 108}};
  const std::string text = to_json_text(result, partial);
  EXPECT_SAME_TEXT(text, dumped(result, partial));
  EXPECT_NE(text.find(",\"partial\":true,\"positions_planned\":108,\"positions_used\":61"),
            std::string::npos);
  // A member replacing one to_json made, one sorting before "axes", one replacing "axes" (its
  // placeholders gone with it).
  const json replacing{{"norm", "replaced"}, {"a", {1, 2}}, {"schema", nullptr}};
  EXPECT_SAME_TEXT(to_json_text(result, replacing), dumped(result, replacing));
  const json no_axes{{"axes", {{"X", {{"tumble", {{"residuals", "\x01"}}}}}}}};
  EXPECT_SAME_TEXT(to_json_text(result, no_axes), dumped(result, no_axes));
  EXPECT_SAME_TEXT(to_json_text(result, json::object()), dumped(result));
}

TEST(CalibrationJsonText, AxesWithoutATumbleAndEmptyResiduals) {
  CalibrationResult result = example_result();
  result.axes[0]->tumble.reset();
  result.axes[0]->tumble_check.reset();
  result.axes[0]->budget.reset();
  result.axes[2].reset();
  EXPECT_SAME_TEXT(to_json_text(result), dumped(result));
  EXPECT_EQ(json::parse(to_json_text(result))["axes"].size(), 2u);

  CalibrationResult empty = example_result();
  for (auto& axis : empty.axes) {
    axis->tumble->angle_deg.clear();
    axis->tumble->output_v.clear();
    axis->tumble->residual_v.clear();
  }
  const std::string text = to_json_text(empty);
  EXPECT_SAME_TEXT(text, dumped(empty));
  EXPECT_NE(text.find("\"residuals\":[]"), std::string::npos);

  EXPECT_SAME_TEXT(to_json_text(CalibrationResult{}), dumped(CalibrationResult{}));
}

// The tree without the residuals is to_json's with each tumble's "residuals" null, and nothing
// else changed.
TEST(CalibrationJsonText, TheTreeWithoutResidualsIsToJsonsWithThemNull) {
  const CalibrationResult result = large_result(400);
  json want = to_json(result);
  int tumbles = 0;
  for (auto& [axis, models] : want.at("axes").items())
    if (models.contains("tumble")) {
      ASSERT_EQ(models["tumble"]["residuals"].size(), 400u) << axis;
      models["tumble"]["residuals"] = nullptr;
      ++tumbles;
    }
  EXPECT_EQ(tumbles, 3);
  EXPECT_EQ(to_json_without_residuals(result), want);
}

}  // namespace
}  // namespace calbench::calibration
