// Issue 8: the report says what `calbench calibrate` says: the methods not computed and why, and
// that a calibration covers only part of the plan.
#include <gtest/gtest.h>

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
  const json cal = calibration::to_json(calibration::calibration_from_json(calibration::to_json(result)));
  const json run{{"id", "r1"}, {"state", "failed"}};
  const std::string html = report_html(run, "", cal, {});
  EXPECT_NE(html.find("not computed: norm: 9 well-spread static positions are needed, 6 given"),
            std::string::npos);
  EXPECT_NE(html.find("partial: 31 of 36 positions"), std::string::npos);
}

}  // namespace
}  // namespace calbench::daemon
