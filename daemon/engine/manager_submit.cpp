// Manager::submit: a sequence from a request, parsed and planned without the manager's lock,
// then created on the disk as a run that starts at once or waits in the queue.
#include <algorithm>
#include <cctype>
#include <chrono>
#include <cstdlib>
#include <random>
#include <thread>

#include "calbench/jsonio/parse.hpp"
#include "event_bus.hpp"
#include "manager_detail.hpp"
#include "watchdog_check.hpp"

namespace calbench::daemon {

namespace fs = std::filesystem;
using manager_detail::shutting_down;
using nlohmann::json;

namespace {

// A new run's id, "20261215T104107Z-3f2a": the second it was submitted and 4 hex digits, above
// those of the runs already submitted in that second, so that the ids sort as the runs were
// submitted (GET /api/v1/runs lists them so). Empty when that second has no room left.
std::string new_run_id(const fs::path& runs_dir) {
  const std::time_t t = std::time(nullptr);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y%m%dT%H%M%SZ", std::gmtime(&t));
  const std::string prefix = std::string(stamp) + "-";
  long highest = -1;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(runs_dir, ec)) {
    const std::string name = entry.path().filename().string();
    if (name.size() == prefix.size() + 4 && name.rfind(prefix, 0) == 0)
      highest = std::max(highest, std::strtol(name.c_str() + prefix.size(), nullptr, 16));
  }
  // Random within the room left (the first of a second in the lower half), so that ids stay
  // hard to guess.
  std::random_device rd;
  const long room = highest < 0 ? 0x8000 : std::min(0x100L, 0xffff - highest);
  if (room <= 0) return "";
  const long suffix_value = highest + 1 + long(rd() % unsigned(room));
  char suffix[8];
  std::snprintf(suffix, sizeof suffix, "%04lx", suffix_value);
  return prefix + suffix;
}

json errors_json(const std::vector<sequences::ValidationError>& errors) {
  json list = json::array();
  for (const auto& e : errors)
    list.push_back({{"source", e.source}, {"pointer", e.pointer}, {"reason", e.reason}});
  return list;
}

ApiResult unrunnable(const std::string& error, const std::string& pointer,
                     const std::string& reason) {
  return {
      400,
      {{"error", error},
       {"errors",
        json::array({{{"source", "request body"}, {"pointer", pointer}, {"reason", reason}}})}}};
}

bool names_a_secret(const std::string& key) {
  std::string k = key;
  std::transform(k.begin(), k.end(), k.begin(), [](unsigned char c) { return std::tolower(c); });
  for (const char* word : {"token", "password", "passwd", "secret"})
    if (k.find(word) != std::string::npos) return true;
  return false;
}

void redact(json& j) {
  if (j.is_object()) {
    for (auto it = j.begin(); it != j.end(); ++it) {
      if (names_a_secret(it.key()))
        it.value() = "<redacted>";
      else
        redact(it.value());
    }
  } else if (j.is_array()) {
    for (json& element : j) redact(element);
  }
}

// The event that announces a new run (its name, operator and sensor when the sequence has them).
json submitted_event(const sequences::Sequence& sequence, std::size_t total) {
  json submitted{{"run", ""}, {"total_positions", total}, {"queued", false}};
  if (!sequence.name.empty()) submitted["name"] = sequence.name;
  if (!sequence.metadata.operator_name.empty())
    submitted["operator"] = sequence.metadata.operator_name;
  if (!sequence.metadata.sensor_serial.empty())
    submitted["sensor_serial"] = sequence.metadata.sensor_serial;
  return submitted;
}

}  // namespace

json redacted_config(const std::string& config_text) {
  json doc = jsonio::parse_or_discarded(config_text);
  if (doc.is_discarded()) return nullptr;
  redact(doc);
  return doc;
}

std::optional<ApiResult> Manager::split_submission(const std::string& body, Submission& out) {
  out.sequence_text = body;
  json doc = jsonio::parse_or_discarded(body);
  if (!doc.is_object() || (!doc.contains("queue") && !doc.contains("equipment_override")))
    return std::nullopt;
  // "queue" and "equipment_override" sit beside the sequence's keys; the sequence is the rest
  // (run.json keeps that).
  for (const char* key : {"queue", "equipment_override"}) {
    if (!doc.contains(key)) continue;
    if (!doc[key].is_boolean())
      return unrunnable("invalid request", std::string("/") + key,
                        std::string("expected true or false, got ") + doc[key].type_name());
    (key == std::string("queue") ? out.queue : out.equipment_override) = doc[key].get<bool>();
    doc.erase(key);
  }
  out.sequence_text = doc.dump(2) + "\n";
  return std::nullopt;
}

std::optional<ApiResult> Manager::prepare(const std::string& sequence_text, Prepared& out) const {
  try {
    out.sequence = sequences::parse_sequence(sequence_text, "request body", bench_);
  } catch (const sequences::SequenceError& e) {
    return ApiResult{400, {{"error", "invalid sequence"}, {"errors", errors_json(e.errors())}}};
  }
  try {
    out.plan = options_.planner(out.sequence, bench_);
  } catch (const PlanError& e) {
    json list = json::array();
    for (const auto& p : e.problems())
      list.push_back({{"source", "request body"}, {"pointer", p.pointer}, {"reason", p.reason}});
    return ApiResult{400, {{"error", "the sequence cannot run on this bench"}, {"errors", list}}};
  } catch (const std::bad_alloc&) {
    return unrunnable("the sequence cannot run on this bench", "/steps",
                      "the plan does not fit in memory: too many positions");
  }
  if (const auto problems =
          calls_outlasting_watchdog(out.sequence, bench_, out.plan, options_.watchdog_s);
      !problems.empty()) {
    json list = json::array();
    for (const auto& p : problems)
      list.push_back({{"source", "request body"}, {"pointer", p.pointer}, {"reason", p.reason}});
    return ApiResult{
        400, {{"error", "the sequence cannot run under calbenchd's watchdog"}, {"errors", list}}};
  }
  return std::nullopt;
}

ApiResult Manager::submit(const std::string& body) {
  // Only a body that names "queue" can ask to wait for the bench; any other is refused at once
  // while the bench is busy, before it is even parsed: a big sequence then costs nothing.
  const bool may_queue = body.find("\"queue\"") != std::string::npos;
  bool own_start = false;
  {
    std::lock_guard lock(mutex_);
    reap_finished_locked();
    if (closing_) return {503, {{"error", shutting_down}}};
    if (auto refused = refuse_start_locked()) {
      if (!may_queue) return *refused;
    } else {
      starting_ = true;
      own_start = true;
    }
  }
  const StartingGuard release(*this, own_start);

  Submission submission{body, false};
  if (may_queue || body.find("\"equipment_override\"") != std::string::npos)
    if (auto refused = split_submission(body, submission)) return *refused;
  if (may_queue) {
    if (!own_start && !submission.queue) {
      std::lock_guard lock(mutex_);
      if (auto refused = refuse_start_locked()) return *refused;
      return {409, {{"error", "the bench was busy: send the run again"}}};
    }
  }

  // Parsing and planning without the lock: every other request is answered meanwhile.
  Prepared prepared;
  if (auto refused = prepare(submission.sequence_text, prepared)) return *refused;
  const std::size_t total = prepared.plan.positions.size();
  records::RunInfo info;
  if (json sequence = jsonio::parse_or_discarded(submission.sequence_text); sequence.is_object())
    info.sequence = std::move(sequence);
  info.sequence_text = submission.sequence_text;
  info.bench = options_.bench_text.empty() ? json(nullptr) : redacted_config(options_.bench_text);
  info.software_version = options_.software_version;
  info.state = "created";
  info.total_positions = total;
  // Last: a DUT registered with the run is added only once nothing else refuses it.
  if (auto refused = check_records(prepared.sequence, submission.equipment_override, info))
    return *refused;
  json submitted = submitted_event(prepared.sequence, total);

  std::unique_lock lock(mutex_);
  if (closing_) return {503, {{"error", shutting_down}}};
  std::string id = new_run_id(options_.data_dir / "runs");
  while (id.empty() || fs::exists(run_dir(id))) {
    std::this_thread::sleep_for(std::chrono::milliseconds(10));  // the next second
    id = new_run_id(options_.data_dir / "runs");
  }
  info.id = id;
  submitted["run"] = id;
  if (!own_start)
    return enqueue_locked(id, std::move(info), std::move(prepared), std::move(submitted));
  return start_submitted_locked(lock, id, std::move(info), std::move(prepared), submitted);
}

ApiResult Manager::enqueue_locked(const std::string& id, records::RunInfo info, Prepared prepared,
                                  json submitted) {
  // The bench is (or was a moment ago) busy: the run waits in the queue, on the disk too, so
  // that a restarted daemon keeps it. The dispatcher starts it when the bench frees.
  if (queue_.size() >= options_.max_queued)
    return {409,
            {{"error", "the queue is full (" + std::to_string(options_.max_queued) + " runs)"},
             {"queue", queue_json_locked()}}};
  const fs::path dir = run_dir(id);
  info.state = "queued";
  info.queued = manager_detail::now_iso();
  try {
    fs::create_directories(dir);
    fs::permissions(dir, manager_detail::run_dir_perms);
    records::write_run_info(dir / "run.json", info);
  } catch (const std::exception& e) {
    return {500, {{"error", "cannot create run " + id + ": " + e.what()}}};
  }
  const std::size_t total = prepared.plan.positions.size();
  queue_.push_back({id, total, *info.queued, std::make_shared<Prepared>(std::move(prepared))});
  const std::size_t place = queue_.size() - 1;
  submitted["queued"] = true;
  submitted["queue_position"] = place;
  events_.publish("submitted", submitted);
  publish_queue_locked();
  dispatch_.notify_all();
  return {202,
          {{"id", id}, {"total_positions", total}, {"queued", true}, {"queue_position", place}}};
}

ApiResult Manager::start_submitted_locked(std::unique_lock<std::mutex>& lock, const std::string& id,
                                          records::RunInfo info, Prepared prepared,
                                          const json& submitted) {
  // The probe uses the instruments from its own thread: the campaign waits until it is done.
  probe_done_.wait(lock, [&] { return !probing_; });
  if (closing_) return {503, {{"error", shutting_down}}};
  const std::size_t total = prepared.plan.positions.size();
  const fs::path dir = run_dir(id);
  try {
    fs::create_directories(dir);
    fs::permissions(dir, manager_detail::run_dir_perms);
    info.started = manager_detail::now_iso();
    records::write_run_info(dir / "run.json", info);
    events_.publish("submitted", submitted);
    start_campaign_locked(id, std::move(prepared), false);
  } catch (const std::exception& e) {
    return {500, {{"error", "cannot create run " + id + ": " + e.what()}}};
  }
  return {201, {{"id", id}, {"total_positions", total}}};
}

}  // namespace calbench::daemon
