#include "file_sinks.hpp"

#include <fstream>
#include <ostream>
#include <utility>

#include "calbench/base/files.hpp"
#include "calbench/jsonio/parse.hpp"
#include "calbench/records/journal.hpp"
#include "calbench/records/run_info.hpp"
#include "engine/run_files.hpp"

namespace calbench::daemon {

void CalibrationJsonFile::record(const JournaledRecord& journaled) {
  if (journaled.get<records::SweepComplete>() && journaled.calibration)
    write_calibration_json(path_, *journaled.calibration.text);
}

void CalibrationJsonFile::end(RunEnding& ending) {
  if (ending.computed_at_end && ending.calibration)
    write_calibration_json(path_, *ending.calibration.text);
}

nlohmann::json read_run_info(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) return nlohmann::json::object();
  try {
    return jsonio::parse(in);
  } catch (...) {
    return nlohmann::json::object();
  }
}

namespace {

// run.json as it is on disk, or a run's info without any key when it cannot be read (missing,
// not JSON, a member of the wrong type): the sink then writes what it knows.
records::RunInfo run_info_or_empty(const std::filesystem::path& path) {
  try {
    return records::read_run_info(path);
  } catch (const records::RecordError&) {
    return records::run_info_from_json(nlohmann::json::object());
  }
}

}  // namespace

void RunInfoFile::instruments_opened(const std::vector<std::pair<std::string, std::string>>& ids) {
  records::RunInfo run = run_info_or_empty(path_);
  if (!run.instruments) run.instruments.emplace();
  for (const auto& [name, identity] : ids) (*run.instruments)[name] = identity;
  run.state = "running";
  records::write_run_info(path_, run);
}

void RunInfoFile::write_ending(const RunEnding& ending) {
  run_->state = name_of(ending.state);
  run_->ended = records::now_iso();
  if (!ending.error.empty()) run_->error = ending.error;
  records::write_run_info(path_, *run_);
}

void RunInfoFile::end(RunEnding& ending) {
  run_ = run_info_or_empty(path_);
  write_ending(ending);
}

void RunInfoFile::ended(const RunEnding& ending) {
  try {
    if (!run_) run_ = run_info_or_empty(path_);
    write_ending(ending);
  } catch (const std::exception&) {
  }
}

void ReportFile::record(const JournaledRecord& journaled) {
  if (const auto* sweep = journaled.get<records::SweepComplete>()) {
    if (last_position_ && sweep->last_position == *last_position_ && journaled.calibration.result)
      last_sweep_ = journaled.calibration;
  } else if (journaled.get<records::Reading>()) {
    last_sweep_ = {};  // the run's calibration is then another one, computed at the end
  }
}

void ReportFile::end(RunEnding& ending) {
  // The typed value of the run's calibration, when this sink has it: no reading back its text.
  const RunCalibration kept = std::exchange(last_sweep_, {});
  const calibration::CalibrationResult* typed =
      ending.calibration.result                      ? ending.calibration.result.get()
      : kept && ending.calibration.text == kept.text ? kept.result.get()
                                                     : nullptr;
  const std::filesystem::path journal = dir_ / "journal.jsonl";
  // The journal is read twice, record by record: once for the report's data, once streaming
  // its readings into the annex; neither is held whole.
  JournalDerived derived = derive_from_journal(
      journal,
      DeriveOptions{.readings_csv = false, .calibration_rows = false, .calibration = false});
  const TextSource csv = readings_csv_source(journal, derived);
  const ReportData report = report_data(std::move(derived));
  const nlohmann::json run = read_run_info(dir_ / "run.json");
  base::write_file_atomically(dir_ / "report.html", [&](std::ostream& out) {
    if (typed)
      write_report_html(out, run, csv, typed, ending.calibration.text.get(), report);
    else
      write_report_html(out, run, csv, ending.calibration.text.get(), report);
  });
}

}  // namespace calbench::daemon
