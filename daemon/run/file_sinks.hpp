// The run's files other than the journal and readings.csv: calibration.json, run.json and
// report.html, each written atomically (a reader or a crash never sees half a file).
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>

#include "calbench/records/run_info.hpp"
#include "run_sink.hpp"

namespace calbench::daemon {

// calibration.json: the latest calibration, laid out from its text at each sweep's end, and at
// the run's end when the run's calibration was computed then.
class CalibrationJsonFile : public RunSink {
 public:
  explicit CalibrationJsonFile(std::filesystem::path path) : path_(std::move(path)) {}
  void record(const JournaledRecord& record) override;
  void end(RunEnding& ending) override;

 private:
  const std::filesystem::path path_;
};

// run.json as it is on disk (an empty object when it cannot be read).
nlohmann::json read_run_info(const std::filesystem::path& path);

// run.json's members that the run itself sets: "instruments" and "state" once the bench is
// open, "state", "ended" and "error" at the end (written before the end record, and again
// after it with the state that holds).
class RunInfoFile : public RunSink {
 public:
  explicit RunInfoFile(std::filesystem::path path) : path_(std::move(path)) {}
  void record(const JournaledRecord&) override {}
  void instruments_opened(const std::vector<std::pair<std::string, std::string>>& ids) override;
  void end(RunEnding& ending) override;
  void ended(const RunEnding& ending) override;  // best effort: a full disk may refuse it

 private:
  void write_ending(const RunEnding& ending);
  const std::filesystem::path path_;
  std::optional<records::RunInfo> run_;  // as end() read it
};

// report.html at the end: the run's identity (run.json as written by then), the journal's
// readings, the run's calibration. The page is made from the calibration's typed value where the
// sink has it (the same page as from its text, read back): the one computed at the end, or that
// of the sweep ending at `last_position` (the plan's last), kept from its record to the end when
// it is the run's.
class ReportFile : public RunSink {
 public:
  explicit ReportFile(std::filesystem::path dir,
                      std::optional<std::size_t> last_position = std::nullopt)
      : dir_(std::move(dir)), last_position_(last_position) {}
  void record(const JournaledRecord& record) override;
  void end(RunEnding& ending) override;

 private:
  const std::filesystem::path dir_;
  const std::optional<std::size_t> last_position_;
  RunCalibration last_sweep_;  // with its typed value; empty once a reading comes after it
};

}  // namespace calbench::daemon
