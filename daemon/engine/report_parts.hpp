// The parts report.html is made of, shared by the files that write them (report*.cpp): HTML
// escaping and number formats, the SVG plot, what the page reads of run.json, and one function
// per section. Not an interface: only report.hpp is.
#pragma once

#include <cmath>
#include <optional>
#include <ostream>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "calbench/calibration/calibrate.hpp"
#include "report.hpp"

namespace calbench::daemon::report {

// ---- Text ------------------------------------------------------------------------------------

// `s` with < > & " ' written as HTML entities.
std::string escape(std::string_view s);
// escape(s) onto the stream, a run of plain characters at a time.
void write_escaped(std::ostream& out, std::string_view s);
// printf of one number.
std::string fmt(double v, const char* pattern = "%.6g");

// A number as the calibration JSON carries it: JSON has no NaN or infinity and writes null for
// them, and the page shows such a value as one that is not there.
inline std::optional<double> shown(double v) {
  return std::isfinite(v) ? std::optional<double>(v) : std::nullopt;
}
inline std::optional<double> shown(const std::optional<double>& v) {
  return v ? shown(*v) : std::nullopt;
}

// ---- run.json ----------------------------------------------------------------------------

// What the page shows of run.json, read in one place (report_run). Text members are "" where
// run.json has none; numbers are the sequence's and bench's defaults where absent.
struct ReportRun {
  std::string id, state, started, ended, software_version;
  std::string sequence_name;
  std::string sensor_serial, operator_name, notes;
  std::optional<std::string> temperature_c;  // as recorded, when recorded
  std::string bench_name;
  std::vector<std::pair<std::string, std::string>> instruments;  // name, identification
  std::optional<std::string> uncertainty_inputs;  // the bench config's, as compact JSON
  // The sequence's meter settings and the bench's mains, for a journal without its bench setup
  // and for the noise analysis.
  double nplc = 10;
  double mains_frequency_hz = 50;
  std::optional<double> range_v;          // absent: autorange
  std::optional<double> trigger_delay_s;  // absent: the meter's automatic delay
  bool autozero_off = false;
  std::string range_text, samples_per_position_text, autozero_text, trigger_delay_text;
  std::optional<std::string> time_scale_text;       // a simulated bench's
  std::optional<std::size_t> multisensor_elements;  // declared by a simulated multisensor
};
// Throws RunJsonError naming the pointer of a member of another type than run.json holds.
ReportRun report_run(const nlohmann::json& run);

// ---- Conditions (report_conditions.cpp) --------------------------------------------------

// The temperature and humidity rows of the measurement conditions: as the environment sensor
// measured them (mean, min and max, how many readings), else the temperature the sequence
// declares, else "not recorded".
void write_environment_rows(std::ostream& h, const ReportRun& run, const ReportData& data);

// ---- Figures (report_figures.cpp) --------------------------------------------------------

struct Series {
  std::vector<double> x, y;
  std::string kind = "points";  // "points", "line", "flagged"
  std::string colour = "#1f5fa8";
};

struct PlotOptions {
  std::string title, x_label, y_label;
  bool log_x = false, log_y = false;
  bool zero_line = false;
  std::optional<std::pair<double, double>> x_range;
};

// A plot of several series, 520 x 300 px, as inline SVG: nice-number ticks, titles clear of the
// tick labels, fitted curves as lines, flagged points as red rings. "" when no point is drawable.
std::string svg_plot(const PlotOptions& o, const std::vector<Series>& series);

// Per axis with a tumble fit: the paper's three figures (output, corrected for the additive
// error, corrected for both) with the fitted curve, and the residuals of the paper's method and
// of the tumble fit with a zero line and the flagged outliers ringed.
void write_axis_figures(std::ostream& h, const calibration::AxisCalibration& axis);

// ---- Tables (report_tables.cpp) ----------------------------------------------------------

// The partial mark and the methods not computed.
void write_marks(std::ostream& h, const calibration::CalibrationResult& cal);
// The results per axis (values with U and k), the pendulous directions, the paper's Tables 1
// and 2 beside the models, and the uncertainty budgets.
void write_results(std::ostream& h, const calibration::CalibrationResult& cal);
// The three-axis models with the verdict of which to trust, and the gravity-norm model.
void write_three_axis_and_norm(std::ostream& h, const calibration::CalibrationResult& cal);
// Every number of the calibration JSON by its JSON pointer, %.10g, as table rows: the annex
// that makes the page a complete record of the calibration.
void write_annex_rows(std::ostream& h, const calibration::CalibrationResult& cal);

// ---- Noise (report_noise.cpp) ------------------------------------------------------------

// The Noise section of the dwell positions; "" for a run without any.
std::string noise_section(const ReportRun& run, const ReportData& data);

}  // namespace calbench::daemon::report
