// The parts report.html is made of, shared by the files that write them (report*.cpp): HTML
// escaping and number formats, the SVG plot, what the page reads of run.json, and one function
// per section. Not an interface (only report.hpp is), but for CertificateBlock: what turns the
// report into a certificate, filled by whoever holds the lab's records.
#pragma once

#include <cmath>
#include <nlohmann/json.hpp>
#include <optional>
#include <ostream>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

#include "calbench/calibration/calibrate.hpp"
#include "report.hpp"

namespace calbench::daemon {

// ---- The certificate (ISO/IEC 17025:2017 7.8.2.1, 7.8.4.1) --------------------------------

// One piece of reference equipment of the run as the certificate cites it.
struct CertificateEquipment {
  std::string instrument;          // the bench config's name ("dmm-x", "sweep")
  std::string description;         // manufacturer, model, serial ("HP 34401A s/n 3146A12345")
  std::string asset_number;        // the lab's number; "" when the bench ties it to no asset
  std::string certificate_number;  // its own calibration certificate; "" when none
  std::string due_date;            // YYYY-MM-DD, "" when none
  // true: the budget used the certificate's stated U and k; false: the data sheet's
  // specification (the data-sheet fallback, labelled so on the certificate).
  bool budget_uses_certificate = false;
  bool past_due = false;  // due before the calibration (the run's override allowed it)
  // The certificate's stated U and k as the budget used them ("U = 0.0012 % of reading +
  // 0.0002 % of range, k = 2 (10 V range)"); "" when the budget did not use them.
  std::string stated_uncertainty;
};

// The reference equipment as run.json's `equipment` records it (the submit's check against the
// record store: asset, due date, past due, the certificate and whether the budget used it), in
// the bench config's order of instruments; empty for a run with no asset.
std::vector<CertificateEquipment> equipment_of_run_json(const nlohmann::json& run);

// What makes a report a certificate: without it the page is a draft and says so on every page.
// Every text is printed as given (escaped); an empty one prints "not stated".
struct CertificateBlock {
  std::string number;  // unique across the lab (the record store allocates it)
  int revision = 1;
  std::string reissue_reason;  // "" for revision 1
  std::string issued_date;     // date of issue, YYYY-MM-DD
  std::string signatory, signatory_role;
  std::string lab_name, lab_address;
  std::string place;  // where the calibration was made ("" : at the laboratory's address)
  std::string customer, customer_address;
  std::string dut_manufacturer, dut_model, dut_serial, dut_description;
  std::string received_date;  // "" : not stated (where it does not matter)
  std::vector<CertificateEquipment> equipment;
  std::string traceability;  // the lab's statement; "" : the default statement (report)
};

// A CertificateBlock from its JSON form (docs/file-formats.md "Certificate block"); throws
// std::invalid_argument naming `source`, the member's pointer and why for a member of another
// type, an unknown member, or a missing number, issued_date, signatory or lab_name.
CertificateBlock certificate_block_from_json(const nlohmann::json& j, std::string_view source);

}  // namespace calbench::daemon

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
  std::vector<CertificateEquipment> equipment;                   // equipment_of_run_json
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
// The results per axis (values with U and k, and the reason for each k), the pendulous
// directions, the paper's Tables 1 and 2 beside the models.
// Values with a budget are shown with U and k; values without one with no uncertainty beside
// them, and their fit-only u (k = 1) in a table of their own.
void write_results(std::ostream& h, const calibration::CalibrationResult& cal,
                   const nlohmann::json& cal_json);
// The three-axis models with the verdict of which to trust, and the gravity-norm model.
void write_three_axis_and_norm(std::ostream& h, const calibration::CalibrationResult& cal,
                               const nlohmann::json& cal_json);
// Every number of the calibration JSON (`calibration_text`, to_json_text of the calibration) by
// its JSON pointer, %.10g, as table rows: the annex that makes the page a complete record of the
// calibration.
void write_annex_rows(std::ostream& h, std::string_view calibration_text);

// ---- Certificate and budgets (report_certificate.cpp, report_budgets.cpp) -----------------

// The print style: A4, and on every printed page the page's identification (the certificate's
// number and revision, or "draft" with the run id) and "page n of m" in the margin boxes.
void write_print_style(std::ostream& h, const ReportRun& run, const CertificateBlock* cert);
// The title, the banner of a draft, and the certificate's identification table: number,
// revision, date of issue, laboratory, customer, item, dates of calibration.
void write_certificate_head(std::ostream& h, const ReportRun& run, const CertificateBlock* cert);
// The reference equipment with their certificates, due dates and which the budget used.
void write_equipment(std::ostream& h, const ReportRun& run, const CertificateBlock* cert);
// Traceability, the statements every certificate carries, and the signatory block.
void write_certificate_end(std::ostream& h, const ReportRun& run, const CertificateBlock* cert);
// The bench's declared uncertainty inputs (run.json bench.uncertainty_inputs) as a table.
void write_uncertainty_inputs(std::ostream& h, const nlohmann::json& run);
// The temperature: as measured when the run records it, else "not recorded"; the value the
// budget uses and the reference temperature at which the results hold.
// The temperature rows of the conditions; with `measured`, the environment sensor's rows are
// written before these and the temperature itself is not repeated.
void write_temperature_rows(std::ostream& h, const ReportRun& run, const nlohmann::json& run_json,
                            bool measured);

// The budget of one quantity in calibration.json's shape (docs/file-formats.md
// "uncertainty_budget"): nullptr when `j` is not one.
const nlohmann::json* budget_in(const nlohmann::json& uncertainty_budget, std::string_view key);
// "value &plusmn; U" rounded as GUM 7.2.6 with "(k = ...)", from a budget's JSON.
std::string budget_value_cell(const nlohmann::json& budget);
// "k = 1.69: t for nu_eff = 12 at 95 %" and the like: the coverage factor and its reason.
std::string coverage_reason(const nlohmann::json& budget);
// Every budgeted quantity of calibration.json in one table: the result with U, k and the
// reason for k.
void write_coverage_factors(std::ostream& h, const nlohmann::json& calibration);
// Every uncertainty_budget of calibration.json, each quantity's table, in the file's order.
void write_budgets(std::ostream& h, const nlohmann::json& calibration);

// ---- Noise (report_noise.cpp) ------------------------------------------------------------

// The Noise section of the dwell positions; "" for a run without any.
std::string noise_section(const ReportRun& run, const ReportData& data);

}  // namespace calbench::daemon::report
