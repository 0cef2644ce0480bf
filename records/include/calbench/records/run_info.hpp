// run.json, the run's info: what was asked (the sequence), on what (the bench config, the
// instruments' identities), by which software, and where the run stands (state, times, error).
// The only code that knows run.json's keys: every reader and writer of the file goes through
// RunInfo, as every reader of the journal goes through records.hpp.
//
// The file is the object that to_json makes, written as dump(2) and a newline (keys in
// alphabetical order, invalid UTF-8 replaced). A file read and written back unchanged is the
// same bytes: keys this version does not know are kept as they were, and a key that may be
// absent is an optional here, absent again when written. The exceptions are the keys calbenchd
// writes when it creates a run (schema, id, state, started, software_version): a file without
// one of them gains it, empty, when written back.
#pragma once

#include <cstdint>
#include <filesystem>
#include <map>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "calbench/records/records.hpp"

namespace calbench::records {

struct RunInfo {
  std::string schema = "calbench.run/1";
  std::string id;  // the run directory's name
  // created, queued, running, or the state the run ended or stopped in (completed, aborted,
  // failed, interrupted, paused, waiting-for-operator): what the engine last wrote. The
  // journal, not this, is the truth about a run's state.
  std::string state;
  std::optional<std::string> queued;           // when it joined the queue (ISO 8601 UTC), if it did
  std::string started;                         // when its campaign last started; "" before that
  std::optional<std::string> ended;            // when its campaign last ended or stopped
  std::optional<std::string> error;            // why it failed or stopped, when it did
  std::optional<std::size_t> total_positions;  // the plan's positions
  // The sequence as submitted (its text, what a resume parses again) and as a JSON object.
  std::optional<std::string> sequence_text;
  std::optional<nlohmann::json> sequence;
  // The bench config the run was submitted to, secrets redacted (an object), or null when the
  // daemon had none as JSON.
  std::optional<nlohmann::json> bench;
  // Each instrument's identity, by instrument name (*IDN? of a meter, a stage's description),
  // as the campaign found them when it opened the bench.
  std::optional<std::map<std::string, std::string>> instruments;
  std::string software_version;
  // Automatic resumes since an operator last started or resumed the run.
  std::optional<std::uint32_t> auto_resumes;
  // The reference equipment as checked when the run was submitted (an object: each instrument's
  // asset and due date, whether it was past due, and the override that allowed it;
  // docs/file-formats.md "run.json").
  std::optional<nlohmann::json> equipment;
  // Keys this version does not know, with their values, written back as they were read.
  nlohmann::json unknown = nlohmann::json::object();

  bool operator==(const RunInfo&) const = default;
};

// Throws RecordError for a document that is not an object or a known key whose value has the
// wrong type: the pointer of the value, and as the reason "expected " and what the value must be
// ("expected an object"). Any key may be absent.
RunInfo run_info_from_json(const nlohmann::json& json);
nlohmann::json to_json(const RunInfo& info);
// The file's text: to_json(info) as dump(2) and a newline.
std::string run_info_text(const RunInfo& info);

// What a run needs to be summarised and resumed that run_info_from_json does not demand (a
// hand-made file of budget inputs has neither): total_positions and sequence_text. Throws
// RecordError naming the first that is missing.
void require_run_keys(const RunInfo& info);
// The bench config the run was submitted to (an object); throws RecordError when the run has
// none (absent or null).
const nlohmann::json& bench_config_of(const RunInfo& info);

// A run.json that cannot be read: what() is "FILE: POINTER: reason" (without the pointer when
// the whole file is at fault: missing, not JSON, not an object).
class RunInfoFileError : public RecordError {
 public:
  RunInfoFileError(std::filesystem::path file, std::string pointer, const std::string& reason);
  const std::filesystem::path& file() const { return file_; }
  const char* what() const noexcept override { return message_.c_str(); }

 private:
  std::filesystem::path file_;
  std::string message_;
};

// Throws RunInfoFileError: the file cannot be read, is not JSON (the reason then has the line
// and column; jsonio's limits apply), or run_info_from_json refuses it.
RunInfo read_run_info(const std::filesystem::path& path);
// Written beside and renamed after an fdatasync: a reader or a crash never sees half a file.
// Throws std::system_error naming the file.
void write_run_info(const std::filesystem::path& path, const RunInfo& info);

}  // namespace calbench::records
