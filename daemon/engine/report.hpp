// report.html of a run: one self-contained page, printable to A4 by a browser (every printed
// page carries the page's identification and "page n of m"): a calibration certificate when
// given the certificate's data, else a draft that says it is not one; the run's
// identity and measurement conditions, the results per axis rounded by GUM 7.2.6 with U and k,
// the uncertainty budgets, the lack-of-fit verdicts, the three-axis and norm models, the figures
// as inline SVG, the noise of the dwell positions, and the annexes (every number of the
// calibration by its JSON pointer, readings.csv).
#pragma once

#include <iosfwd>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calbench/calibration/calibrate.hpp"
#include "calbench/records/records.hpp"
#include "run_files.hpp"

namespace calbench::daemon {

// The certificate's own data (report_parts.hpp): with it the page is a calibration certificate;
// without it (nullptr, the default) a draft that says on every page that it is not one.
struct CertificateBlock;

// What the report shows beside the calibration, from the journal.
struct ReportData {
  std::optional<records::BenchSetup> bench;  // nullopt: a journal before the records library
  std::vector<records::Reading> dwell_readings;
  std::map<std::string, SweptSums> swept;  // by channel key: u_x.., ref_x..
  bool any_sweep = false;
  // The environment sensor's readings (report_conditions.cpp); nullopt: none were journaled.
  std::optional<records::ConditionsSummary> conditions = std::nullopt;
};
ReportData report_data(JournalDerived&& derived);

// The page, written to `out` as it is made: the per-position tables (the annex, readings.csv)
// grow with the run and are never held whole. `run` is the run's run.json; `calibration` the
// run's latest calibration (nullptr: none yet). Throws RunJsonError for a run.json member of
// another type than run.json holds.
void write_report_html(std::ostream& out, const nlohmann::json& run, const TextSource& csv,
                       const calibration::CalibrationResult* calibration, const ReportData& data,
                       const CertificateBlock* certificate = nullptr);
// The same with the calibration's to_json_text (`calibration_text`, nullptr: made here), which
// the caller holds already (a run's calibration.json as the daemon made it from `calibration`):
// Annex A reads its numbers.
void write_report_html(std::ostream& out, const nlohmann::json& run, const TextSource& csv,
                       const calibration::CalibrationResult* calibration,
                       const std::string* calibration_text, const ReportData& data,
                       const CertificateBlock* certificate = nullptr);
// The same from the calibration JSON as a tree, or as its text (calibrate_rows_text; read
// without a tree of its residuals). Both throw calibration::CalibrationJsonError for a
// calibration that cannot be read.
void write_report_html(std::ostream& out, const nlohmann::json& run, const TextSource& csv,
                       const nlohmann::json* calibration, const ReportData& data,
                       const CertificateBlock* certificate = nullptr);
void write_report_html(std::ostream& out, const nlohmann::json& run, const TextSource& csv,
                       const std::string* calibration_text, const ReportData& data,
                       const CertificateBlock* certificate = nullptr);
// The same page in memory (the live report over HTTP, tests).
std::string report_html(const nlohmann::json& run, const std::string& csv_text,
                        const calibration::CalibrationResult* calibration, const ReportData& data,
                        const CertificateBlock* certificate = nullptr);
std::string report_html(const nlohmann::json& run, const std::string& csv_text,
                        const std::optional<nlohmann::json>& calibration, const ReportData& data,
                        const CertificateBlock* certificate = nullptr);

}  // namespace calbench::daemon
