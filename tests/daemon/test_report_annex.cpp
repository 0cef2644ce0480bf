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

#include "calbench/calibration/paper_example.hpp"
#include "calbench/calibration/result_json.hpp"
#include "calbench/jsonio/text.hpp"
#include "engine/report_parts.hpp"
#include "engine/run_files.hpp"

namespace calbench::daemon {
namespace {

using nlohmann::json;

// The paper's sensor turned through three sweeps of 1080 positions, three samples each, with
// a deterministic scatter so that every residual differs.
std::vector<calibration::Reading> long_run_rows() {
  const calibration::SensorModel sensor = calibration::paper_example_sensor();
  std::vector<calibration::Reading> rows;
  std::size_t position = 0;
  unsigned scatter = 24;
  const auto next_scatter_v = [&] {
    scatter = scatter * 1103515245u + 12345u;
    return (double((scatter >> 8) % 2001) - 1000.0) * 1e-7;
  };
  for (calibration::Axis axis : calibration::all_axes)
    for (int k = 0; k < 1080; ++k) {
      const double angle = double(k) / 3.0;
      const calibration::Vector3 f = calibration::paper_example_force_g(axis, angle);
      records::Reading r;
      r.step = std::size_t(calibration::index_of(axis));
      r.position = position++;
      r.axis = axis;
      r.angle_deg = angle;
      r.commanded_deg = r.measured_deg = {angle, 0.0};
      r.f_g = f;
      for (calibration::Axis c : calibration::all_axes) {
        const double u = sensor.noiseless_output_v(c, f) + next_scatter_v();
        r.channels[std::size_t(calibration::index_of(c))] =
            records::ChannelSamples{"m", {u - 1e-4, u + next_scatter_v(), u + 1e-4}, 0};
      }
      r.time_s = 0.5 * double(position);
      rows.push_back(records::calibration_row(r, rows.size() + 2));
    }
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
