// Issue 8: the report says what `calbench calibrate` says: the methods not computed and why, and
// that a calibration covers only part of the plan.
#include <gtest/gtest.h>

#include "calbench/calibration/paper_example.hpp"
#include "calbench/calibration/readings_csv.hpp"
#include "calbench/calibration/result_json.hpp"
#include "engine/run_files.hpp"

namespace calbench::daemon {
namespace {

using nlohmann::json;

TEST(ReportMarks, NotComputedReasonsAndPartialRunAreInTheReport) {
  calibration::CalibrationResult result;
  result.not_computed.push_back({"norm", "9 well-spread static positions are needed, 6 given"});
  result.partial = calibration::PartialRun{31, 36};
  // Through the JSON, as the daemon stores it and the report reads it.
  const json cal =
      calibration::to_json(calibration::calibration_from_json(calibration::to_json(result)));
  const json run{{"id", "r1"}, {"state", "failed"}};
  const std::string html = report_html(run, "", cal, {});
  EXPECT_NE(html.find("not computed: norm: 9 well-spread static positions are needed, 6 given"),
            std::string::npos);
  EXPECT_NE(html.find("partial: 31 of 36 positions"), std::string::npos);
}

// Issue 11 §4 (in part): the report gives every budgeted value rounded by GUM 7.2.6 with its U
// and k, the budget tables, the lack-of-fit verdicts, K_ip and d_o, and a zero line under the
// residual plots; a dwell-only run is not "No calibration yet".
TEST(ReportMarks, RoundedResultsBudgetsVerdictsAndFigures) {
  calibration::CalibrationOptions options;
  options.monte_carlo.trials = 2000;
  std::vector<calibration::Reading> readings;
  calibration::NormalSource noise(3);
  const auto sensor = calibration::paper_example_sensor();
  for (calibration::Axis axis : calibration::all_axes)
    for (int k = 0; k < 36; ++k)
      for (int s = 0; s < 3; ++s) {
        calibration::Reading r;
        r.axis_under_test = axis;
        r.angle_deg = 10.0 * k;
        r.specific_force_g = calibration::paper_example_force_g(axis, 10.0 * k);
        for (calibration::Axis c : calibration::all_axes)
          r.output[std::size_t(calibration::index_of(c))] =
              sensor.noiseless_output_v(c, *r.specific_force_g) + 50e-6 * noise.next();
        readings.push_back(r);
      }
  const auto result = calibration::calibrate(calibration::group_positions(readings),
                                             calibration::Method::all, options);
  const json cal = calibration::to_json(result);
  const json run{
      {"id", "r2"},
      {"state", "completed"},
      {"sequence", {{"name", "paper-3axis"}, {"meter", {{"nplc", 10}, {"range_v", 10}}}}},
      {"bench", {{"name", "simulated paper bench"}, {"mains_frequency_hz", 50}}}};
  const std::string html = report_html(run, "", cal, {});
  for (const char* axis : {"X", "Y", "Z"}) {
    const json& b = cal["axes"][axis]["tumble"]["uncertainty_budget"];
    for (const char* key : {"scale_factor_v_per_g", "bias_v"}) {
      const std::string rounded = b[key]["rounded"]["value"].get<std::string>() + " &plusmn; " +
                                  b[key]["rounded"]["U"].get<std::string>();
      EXPECT_NE(html.find(rounded), std::string::npos) << axis << " " << key << ": " << rounded;
    }
  }
  EXPECT_NE(html.find("Uncertainty budgets"), std::string::npos);
  EXPECT_NE(html.find("meter gain"), std::string::npos);
  EXPECT_NE(html.find("K_ip"), std::string::npos);
  EXPECT_NE(html.find("d_o"), std::string::npos);
  EXPECT_NE(html.find("lack of fit"), std::string::npos);
  EXPECT_NE(html.find("Three-axis model with second-order terms"), std::string::npos);
  EXPECT_NE(html.find("residuals of the paper&#39;s method"), std::string::npos);
  EXPECT_NE(html.find("stroke='#000'"), std::string::npos) << "a zero line under residuals";
  EXPECT_NE(html.find("simulated paper bench"), std::string::npos);
  EXPECT_EQ(html.find("<script"), std::string::npos);

  // A completed dwell-only run.
  const std::string dwell = report_html(run, "", std::nullopt, {});
  EXPECT_EQ(dwell.find("No calibration yet"), std::string::npos);
  EXPECT_NE(dwell.find("has no sweep"), std::string::npos);
}

// Issue 26 item 1 (the report's share): the report reads run.json typed. A null sequence or
// bench (a daemon without a bench config writes "bench": null) reads as absent; a member of
// another type is refused with its JSON pointer, never a nlohmann type_error.
TEST(ReportMarks, ARunJsonMemberOfAnotherTypeIsRefusedWithItsPointer) {
  const std::string html = report_html(
      json{{"id", "r1"}, {"sequence", nullptr}, {"bench", nullptr}}, "", std::nullopt, {});
  EXPECT_NE(html.find("<h1>Calibration report (draft): run r1</h1>"), std::string::npos);
  const auto refused = [](const json& run) -> std::string {
    try {
      report_html(run, "", std::nullopt, {});
    } catch (const RunJsonError& e) {
      EXPECT_NE(std::string(e.what()).find(e.pointer()), std::string::npos) << e.what();
      return e.pointer();
    }
    return "accepted";
  };
  EXPECT_EQ(refused(json{{"id", 3}}), "/id");
  EXPECT_EQ(refused(json{{"sequence", 3}}), "/sequence");
  EXPECT_EQ(refused(json{{"sequence", {{"meter", {{"nplc", "ten"}}}}}}), "/sequence/meter/nplc");
  EXPECT_EQ(refused(json{{"bench", {{"simulation", {{"multisensor", {{"elements", "9"}}}}}}}}),
            "/bench/simulation/multisensor/elements");
  EXPECT_EQ(refused(json{{"instruments", json::array()}}), "/instruments");
  EXPECT_EQ(refused(json::array()), "");
}

// The pendulous direction's paragraph counts the positions of the tumble fit.
TEST(ReportMarks, ThePendulousDirectionSaysHowManyPositionsTheFitUsed) {
  const calibration::CalibrationResult result = calibration::calibrate(
      calibration::group_positions(calibration::read_readings_csv(
          std::string(CALBENCH_SOURCE_DIR) + "/calibration/data/paper-example.csv")),
      calibration::Method::tumble);
  const std::string html = report_html(json{{"id", "r"}}, "", &result, {});
  EXPECT_NE(html.find("36 positions, harmonics up to 3"), std::string::npos);
}

}  // namespace
}  // namespace calbench::daemon
