// Resuming a run: by an operator's request (POST .../resume of a run that is not running), and
// at start-up the run that held the bench when the previous daemon died (DATA/current-run),
// at most max_auto_resumes times in a row.
#include <algorithm>

#include "calbench/base/files.hpp"
#include "calbench/jsonio/parse.hpp"
#include "calbench/records/journal.hpp"
#include "manager_detail.hpp"
#include "run_files.hpp"

namespace calbench::daemon {

namespace fs = std::filesystem;
using manager_detail::shutting_down;
using nlohmann::json;

namespace {

// run.json's count of automatic resumes since an operator last started or resumed the run,
// written before the campaign starts so that a resume that kills the daemon again counts.
void set_auto_resumes(const fs::path& run_json, std::uint32_t count) {
  records::RunInfo info = records::read_run_info(run_json);
  if (info.auto_resumes.value_or(0) == count) return;
  info.auto_resumes = count;
  records::write_run_info(run_json, info);
}

// Whether the run's last session (from its last start or resumed record) has no end or
// shutdown record: the daemon died under it (a crash, SIGKILL, systemd's watchdog).
bool session_left_open(const fs::path& journal) {
  bool open = false;
  records::JournalReader reader(journal);
  while (const auto r = reader.next()) {
    if (r->get<records::Start>() || r->get<records::Resumed>())
      open = true;
    else if (r->get<records::End>() || r->get<records::Shutdown>())
      open = false;
  }
  return open;
}

// run.json's `equipment` after the check at a resume: an instrument whose asset fell due since
// the last check is marked past due with its due date (the override that allowed it is the
// run's), an instrument the earlier check did not have is added; every other key stays.
void record_resume_check(const fs::path& run_json, const json& rechecked) {
  if (!rechecked.is_object() || !rechecked.contains("instruments")) return;
  records::RunInfo info = records::read_run_info(run_json);
  json merged = info.equipment && info.equipment->is_object() ? *info.equipment : rechecked;
  for (const auto& [name, now] : rechecked["instruments"].items()) {
    json& held = merged["instruments"][name];
    if (!held.is_object() || (now.value("past_due", false) && !held.value("past_due", false)))
      held.update(now);
  }
  if (rechecked.value("override", false)) merged["override"] = true;
  if (info.equipment == merged) return;
  info.equipment = std::move(merged);
  records::write_run_info(run_json, info);
}

}  // namespace

fs::path Manager::current_run_path() const { return options_.data_dir / "current-run"; }

void Manager::mark_current_run(const std::string& id, const char* state) const {
  base::write_file_atomically(current_run_path(),
                              json{{"run", id}, {"state", state}}.dump() + "\n");
}

std::optional<Manager::Prepared> Manager::prepare_resume(const std::string& id,
                                                         ApiResult& error) const {
  const json summary = summaries_.summary(id);
  if (summary.contains("damaged")) {
    error = {409,
             {{"error", "run " + id + " is damaged and cannot be resumed: " +
                            summary["damaged"].get<std::string>()},
              {"damaged", summary["damaged"]}}};
    return std::nullopt;
  }
  const std::string state = summary.value("state", "");
  if (state != "interrupted" && state != "failed") {
    error = {409,
             {{"error", "run " + id + " is " + state +
                            ": only an interrupted, paused or failed run can be resumed"}}};
    return std::nullopt;
  }
  // The summary checked run.json; a race with a hand edit still ends here.
  std::string sequence_text;
  try {
    sequence_text = records::read_run_info(run_dir(id) / "run.json").sequence_text.value_or("");
  } catch (const std::exception&) {
  }
  if (sequence_text.empty()) {
    error = {409, {{"error", "run " + id + " is damaged: run.json has no sequence_text"}}};
    return std::nullopt;
  }
  Prepared prepared;
  try {
    prepared.sequence = sequences::parse_sequence(sequence_text, id + "/run.json", bench_);
    prepared.plan = options_.planner(prepared.sequence, bench_);
  } catch (const std::exception& e) {
    error = {409,
             {{"error", std::string("the run's sequence no longer fits this bench: ") + e.what()}}};
    return std::nullopt;
  }
  // The reference equipment again, as at submission: an asset may have fallen due since the run
  // began. The override that counts is the run's own (run.json's, or its sequence's).
  const fs::path run_json = run_dir(id) / "run.json";
  try {
    const std::optional<json> equipment = records::read_run_info(run_json).equipment;
    const bool run_override =
        equipment && equipment->is_object() && equipment->value("override", false);
    records::RunInfo rechecked;
    if (std::optional<ApiResult> refused =
            check_records(prepared.sequence, run_override, rechecked)) {
      error = std::move(*refused);
      error.status = error.status == 400 ? 409 : error.status;
      error.body["error"] = "run " + id + " cannot be resumed: " + error.body.value("error", "");
      return std::nullopt;
    }
    if (rechecked.equipment) record_resume_check(run_json, *rechecked.equipment);
  } catch (const std::exception& e) {
    error = {409, {{"error", "run " + id + " cannot be resumed: " + e.what()}}};
    return std::nullopt;
  }
  return prepared;
}

ApiResult Manager::resume_run(const std::string& id) {
  ApiResult refused;
  std::optional<Prepared> prepared = prepare_resume(id, refused);
  if (!prepared) return refused;

  std::unique_lock lock(mutex_);
  if (closing_) return {503, {{"error", shutting_down}}};
  probe_done_.wait(lock, [&] { return !probing_; });
  if (closing_) return {503, {{"error", shutting_down}}};
  try {
    // An operator's resume: the automatic ones count afresh from here.
    set_auto_resumes(run_dir(id) / "run.json", 0);
    start_campaign_locked(id, std::move(*prepared), true);
  } catch (const std::exception& e) {
    clear_campaign_locked();
    return {409, {{"error", "run " + id + " cannot be resumed: " + e.what()}}};
  }
  return {202, {{"id", id}, {"state", "resuming"}}};
}

void Manager::auto_resume_at_start() {
  const fs::path marker = current_run_path();
  const auto text = base::read_file(marker);
  if (!text) return;
  AutoResumeReport& report = auto_resume_;
  report.max_attempts = options_.max_auto_resumes;
  // Whatever is decided, the mark has done its work: the next start must not act on it again.
  const auto not_resumed = [&](std::string why) {
    report.reason = std::move(why);
    std::error_code ec;
    fs::remove(marker, ec);
  };
  const json mark = jsonio::parse_or_discarded(*text);
  if (!mark.is_object() || !mark.contains("run") || !mark["run"].is_string())
    return not_resumed(marker.string() + ": not a run mark ({\"run\", \"state\"})");
  const std::string id = mark["run"];
  // Its campaign had not begun: reload_queue has put it back in the queue.
  if (std::find(requeued_at_start_.begin(), requeued_at_start_.end(), id) !=
      requeued_at_start_.end())
    return not_resumed("");
  report.run = id;
  if (!valid_run_id(id)) {
    report.run.clear();
    return not_resumed(marker.string() + ": names no run directory (\"" + id + "\")");
  }
  if (mark.value("state", "") == "stopping")
    return not_resumed("SIGTERM was stopping it when calbenchd ended (an operator's stop)");
  try {
    if (!session_left_open(run_dir(id) / "journal.jsonl"))
      return not_resumed("its journal ends with the run's end or shutdown: nothing to resume");
  } catch (const std::exception& e) {
    return not_resumed(std::string("its journal cannot be read: ") + e.what());
  }
  if (options_.max_auto_resumes <= 0)
    return not_resumed("automatic resume is off (calbenchd --no-auto-resume)");
  const fs::path run_json = run_dir(id) / "run.json";
  int done_before = 0;
  try {
    done_before = int(records::read_run_info(run_json).auto_resumes.value_or(0));
  } catch (const std::exception& e) {
    return not_resumed(std::string("it cannot be resumed: ") + e.what());
  }
  if (done_before >= options_.max_auto_resumes)
    return not_resumed("it was resumed automatically " + std::to_string(done_before) +
                       " times in a row already (calbenchd --max-auto-resumes " +
                       std::to_string(options_.max_auto_resumes) + ")");
  ApiResult refused;
  std::optional<Prepared> prepared = prepare_resume(id, refused);
  if (!prepared) return not_resumed(refused.body.value("error", std::string("cannot resume")));
  std::lock_guard lock(mutex_);
  try {
    // Counted before the campaign starts: a resume that kills the daemon again counts too.
    set_auto_resumes(run_json, std::uint32_t(done_before + 1));
    start_campaign_locked(id, std::move(*prepared), true, done_before + 1);
  } catch (const std::exception& e) {
    clear_campaign_locked();
    return not_resumed(std::string("it cannot be resumed: ") + e.what());
  }
  report.resumed = true;
  report.attempt = done_before + 1;
}

}  // namespace calbench::daemon
