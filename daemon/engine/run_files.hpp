// The files of a run directory that are derived from its journal: readings.csv (the readings
// CSV of `calbench calibrate`, one row per position), calibration.json and report.html.
#pragma once

#include <sys/types.h>

#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <span>
#include <string>
#include <vector>

#include "budget_inputs.hpp"
#include "calbench/calibration/types.hpp"
#include "calbench/records/records.hpp"

namespace calbench::daemon {

// readings.csv of a run, appended one row per position, each row durable (fdatasync) before
// append() returns; never rebuilt while the run goes on.
class ReadingsCsv {
 public:
  // `expected`: the file as the journal says it must be (readings_csv_text of the journal's
  // readings). A file that differs (a crash between the journal and the row, a hand edit, none
  // yet) is written anew (atomically) first.
  ReadingsCsv(std::filesystem::path path, const std::string& expected);
  // Throws std::system_error naming the file; a row written in part is cut off again.
  void append(const records::Reading& reading);
  const std::filesystem::path& path() const { return path_; }

 private:
  std::filesystem::path path_;
  off_t size_ = 0;
};

// Least-squares sums of a channel's per-position mean (y, volts) against the specific force
// along its axis (x, g) over the sweep readings: the report's swept sensitivity per channel,
// the element's reference channel (ref_x..) included, without keeping the readings.
struct SweptSums {
  double n = 0, sx = 0, sy = 0, sxx = 0, sxy = 0;
  void add(double x, double y);
  // The slope, V/g; nullopt unless the channel turned through g (4 positions, variance > 0.5).
  std::optional<double> slope() const;
};

// What the derived files need from a journal, read in one pass (record by record).
struct JournalDerived {
  records::JournalSummary summary;
  // The readings, one per position (the last journaled), in position order: readings.csv's rows.
  std::string readings_csv;
  std::vector<calibration::Reading>
      calibration_rows;  // readings.csv's rows as calibrate reads them
  // For the report: the configuration in effect and the dwell readings (with their samples).
  std::optional<records::BenchSetup> bench;
  std::vector<records::Reading> dwell_readings;
  std::map<std::string, SweptSums> swept;  // by channel key: u_x.., ref_x..
  bool any_sweep = false;
};
// Throws records::JournalError for a journal that cannot be read.
JournalDerived derive_from_journal(const std::filesystem::path& journal);
// The same from records in memory (tests, a journal already read).
JournalDerived derive_from_records(std::span<const records::Record> records);

// readings.csv text of readings, in the order given.
std::string readings_csv_text(std::span<const records::Reading> readings);

// Calibration JSON of readings.csv rows exactly as `calbench calibrate FILE --json` computes it;
// nullopt (and the reason) when no method applies yet.
std::optional<nlohmann::json> calibrate_rows(std::span<const calibration::Reading> rows,
                                             std::string* why = nullptr);
// With a run's budget inputs (budget_inputs.hpp: the bench's Type B inputs, the sequence's range
// and NPLC; range 0 is resolved as the meter's autorange on the data).
std::optional<nlohmann::json> calibrate_rows(std::span<const calibration::Reading> rows,
                                             calibration::CalibrationOptions options,
                                             std::string* why = nullptr);
// The same from readings.csv text.
std::optional<nlohmann::json> calibrate_readings_csv(const std::string& csv_text,
                                                     std::string* why = nullptr);
// With a run's budget inputs (budget_inputs.hpp: the bench's Type B inputs, the sequence's range
// and NPLC; range 0 is resolved as the meter's autorange on the data).
std::optional<nlohmann::json> calibrate_readings_csv(const std::string& csv_text,
                                                     calibration::CalibrationOptions options,
                                                     std::string* why = nullptr);

// What the report shows beside the calibration, from the journal.
struct ReportData {
  std::optional<records::BenchSetup> bench;  // nullopt: a journal before the records library
  std::vector<records::Reading> dwell_readings;
  std::map<std::string, SweptSums> swept;  // by channel key: u_x.., ref_x..
  bool any_sweep = false;
};
ReportData report_data(JournalDerived&& derived);

// Self-contained HTML: figures as inline SVG, tables, the run's identity.
std::string report_html(const nlohmann::json& run, const std::string& csv_text,
                        const std::optional<nlohmann::json>& calibration, const ReportData& data);

void write_atomically(const std::filesystem::path& path, const std::string& contents);

}  // namespace calbench::daemon
