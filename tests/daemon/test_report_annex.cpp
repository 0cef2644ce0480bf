// The report's Annex A (every number of calibration.json by its pointer) of a 3240-position run
// (three sweeps at a third of a degree, as bench_engine's longest run): the rows the page holds
// are those of a walk over the calibration's text, calibration::to_json_text, with printf's
// %.10g, as the annex was first made; the page from the typed calibration and from its text is
// the same.
#include <gtest/gtest.h>

#include <cstdio>
#include <sstream>
#include <string>
#include <vector>

#include "calbench/calibration/result_json.hpp"
#include "calbench/jsonio/text.hpp"
#include "engine/report_parts.hpp"
#include "engine/run_files.hpp"
#include "paper_readings.hpp"

namespace calbench::daemon {
namespace {

using nlohmann::json;

// The paper's sensor turned through three sweeps of 1080 positions, three samples each, with
// a deterministic scatter so that every residual differs.
std::vector<calibration::Reading> long_run_rows() {
  unsigned scatter = 24;
  const auto next_scatter_v = [&] {
    scatter = scatter * 1103515245u + 12345u;
    return (double((scatter >> 8) % 2001) - 1000.0) * 1e-7;
  };
  std::vector<calibration::Reading> rows;
  for (const records::Reading& r : testing::paper_sweep_readings(1080, next_scatter_v))
    rows.push_back(records::calibration_row(r, rows.size() + 2));
  return rows;
}

// Annex A's rows as they were first made: a walk over the calibration's text.
std::string annex_rows_of_text(const calibration::CalibrationResult& cal) {
  std::string rows;
  jsonio::for_each_number(calibration::to_json_text(cal), [&](const std::string& pointer,
                                                              double value) {
    char number[64];
    std::snprintf(number, sizeof number, "%.10g", value);
    rows += "<tr><td class='l'>" + report::escape(pointer) + "</td><td>" + number + "</td></tr>";
  });
  return rows;
}

std::string annex_a_of(const std::string& page) {
  const std::string open = "<tr><th>pointer</th><th>value</th></tr>";
  const std::size_t from = page.find(open);
  const std::size_t to = page.find("</table></section>", from);
  if (from == std::string::npos || to == std::string::npos) return "";
  return page.substr(from + open.size(), to - from - open.size());
}

TEST(ReportAnnex, ThePointersAndNumbersOfTheCalibrationTextOfA3240PositionRun) {
  const auto rows = long_run_rows();
  ASSERT_EQ(rows.size(), 3240u);
  calibration::CalibrationOptions options;
  options.threads = 2;
  calibration::CalibrationResult cal =
      calibration::calibrate(calibration::group_positions(rows), calibration::Method::all, options);
  cal.partial = calibration::PartialRun{3240, 3300};
  ASSERT_TRUE(cal.axes[0] && cal.axes[0]->tumble);
  const json run{{"id", "long"}, {"state", "completed"}};
  const TextSource no_csv = [](const TextSink&) {};
  std::ostringstream from_result;
  write_report_html(from_result, run, no_csv, &cal, {});
  const std::string page = std::move(from_result).str();

  const std::string expected = annex_rows_of_text(cal);
  ASSERT_GT(expected.size(), 500000u);  // the residuals of every position are in it
  const std::string annex = annex_a_of(page);
  EXPECT_EQ(annex.size(), expected.size());
  EXPECT_TRUE(annex == expected);

  const std::string text = calibration::to_json_text(cal);
  std::ostringstream from_text;
  write_report_html(from_text, run, no_csv, &text, {});
  EXPECT_TRUE(std::move(from_text).str() == page);
}

}  // namespace
}  // namespace calbench::daemon
