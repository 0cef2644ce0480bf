#include "manager.hpp"

#include <fstream>
#include <random>
#include <regex>

#include "bench_io.hpp"
#include "calbench/jsonio/parse.hpp"
#include "calbench/sequences/sequence.hpp"
#include "campaign.hpp"
#include "event_bus.hpp"
#include "journal.hpp"
#include "plan.hpp"
#include "run_files.hpp"

namespace calbench::daemon {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

std::string new_run_id() {
  const std::time_t t = std::time(nullptr);
  char stamp[32];
  std::strftime(stamp, sizeof stamp, "%Y%m%dT%H%M%SZ", std::gmtime(&t));
  std::random_device rd;
  char suffix[8];
  std::snprintf(suffix, sizeof suffix, "%04x", unsigned(rd() & 0xffff));
  return std::string(stamp) + "-" + suffix;
}

std::optional<std::string> slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) return std::nullopt;
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

json errors_json(const std::vector<sequences::ValidationError>& errors) {
  json list = json::array();
  for (const auto& e : errors)
    list.push_back({{"source", e.source}, {"pointer", e.pointer}, {"reason", e.reason}});
  return list;
}

}  // namespace

Manager::Manager(instruments::BenchConfig bench, ManagerOptions options,
                 std::unique_ptr<BenchIo> io, EventBus& events)
    : bench_(std::move(bench)), options_(std::move(options)), io_(std::move(io)), events_(events) {
  fs::create_directories(options_.data_dir / "runs");
}

Manager::~Manager() {
  shut_down();
  wait_idle();
}

bool Manager::valid_run_id(const std::string& id) const {
  static const std::regex pattern("[0-9A-Za-z][0-9A-Za-z_-]{0,63}");
  return std::regex_match(id, pattern) && fs::is_directory(run_dir(id));
}

fs::path Manager::run_dir(const std::string& id) const { return options_.data_dir / "runs" / id; }

void Manager::reap_finished() {
  if (campaign_ && campaign_->finished()) {
    campaign_->join();
    campaign_.reset();
    campaign_id_.clear();
  }
}

ApiResult Manager::submit(const std::string& sequence_text) {
  std::lock_guard lock(mutex_);
  reap_finished();
  sequences::Sequence sequence;
  try {
    sequence = sequences::parse_sequence(sequence_text, "request body", bench_);
  } catch (const sequences::SequenceError& e) {
    return {400, {{"error", "invalid sequence"}, {"errors", errors_json(e.errors())}}};
  }
  Plan plan;
  try {
    plan = make_plan(sequence, bench_);
  } catch (const PlanError& e) {
    json list = json::array();
    for (const auto& p : e.problems())
      list.push_back({{"source", "request body"}, {"pointer", p.pointer}, {"reason", p.reason}});
    return {400, {{"error", "the sequence cannot run on this bench"}, {"errors", list}}};
  }
  if (campaign_)
    return {409, {{"error", "a campaign is running on this bench"}, {"run", campaign_id_}}};

  const std::string id = new_run_id();
  const fs::path dir = run_dir(id);
  fs::create_directories(dir);
  json run{
      {"id", id},
      {"schema", "calbench.run/1"},
      {"sequence", jsonio::parse(sequence_text)},
      {"sequence_text", sequence_text},
      {"bench", options_.bench_text.empty() ? json(nullptr)
                                            : jsonio::parse_or_discarded(options_.bench_text)},
      {"software_version", options_.software_version},
      {"started", ""},
      {"state", "created"},
      {"total_positions", plan.positions.size()}};
  {
    const std::time_t t = std::time(nullptr);
    char stamp[32];
    std::strftime(stamp, sizeof stamp, "%Y-%m-%dT%H:%M:%SZ", std::gmtime(&t));
    run["started"] = stamp;
  }
  write_atomically(dir / "run.json",
                   run.dump(2, ' ', false, json::error_handler_t::replace) + "\n");
  campaign_ =
      std::make_unique<Campaign>(id, dir, std::move(sequence), std::move(plan), bench_, *io_,
                                 events_, CampaignOptions{3, options_.software_version}, false);
  campaign_id_ = id;
  campaign_->start();
  return {201, {{"id", id}, {"total_positions", run["total_positions"]}}};
}

ApiResult Manager::start_campaign(const std::string& id, bool resume) {
  const auto text = slurp(run_dir(id) / "run.json");
  if (!text) return {404, {{"error", "run " + id + " has no run.json"}}};
  const json run = jsonio::parse_or_discarded(*text);
  if (run.is_discarded() || !run.contains("sequence_text"))
    return {500, {{"error", "run.json of " + id + " is damaged"}}};
  sequences::Sequence sequence;
  Plan plan;
  try {
    sequence = sequences::parse_sequence(run["sequence_text"].get<std::string>(), id + "/run.json",
                                         bench_);
    plan = make_plan(sequence, bench_);
  } catch (const std::exception& e) {
    return {409,
            {{"error", std::string("the run's sequence no longer fits this bench: ") + e.what()}}};
  }
  campaign_ = std::make_unique<Campaign>(id, run_dir(id), std::move(sequence), std::move(plan),
                                         bench_, *io_, events_,
                                         CampaignOptions{3, options_.software_version}, resume);
  campaign_id_ = id;
  campaign_->start();
  return {202, {{"id", id}, {"state", "resuming"}}};
}

json Manager::status_json(const std::string& id) const {
  if (campaign_ && campaign_id_ == id) {
    const RunSnapshot s = campaign_->snapshot();
    json j{{"id", id},
           {"state", name_of(s.state)},
           {"progress", {{"done", s.done}, {"total", s.total}}},
           {"current_step", s.current_step ? json(*s.current_step) : json(nullptr)},
           {"current_step_type", s.current_step_type},
           {"eta_s", s.eta_s ? json(*s.eta_s) : json(nullptr)},
           {"last_error", s.last_error.empty() ? json(nullptr) : json(s.last_error)}};
    if (!s.prompt.empty()) j["prompt"] = s.prompt;
    return j;
  }
  // Not running: everything from the run's files.
  const fs::path dir = run_dir(id);
  const json run = jsonio::parse_or_discarded(slurp(dir / "run.json").value_or("{}"));
  const auto records = read_journal(dir / "journal.jsonl").records;
  std::size_t done = 0;
  std::string last_error;
  for (const auto& r : records) {
    if (r.value("type", "") == "reading") ++done;
    if (r.value("type", "") == "fault") last_error = r.value("error", "");
    if (r.value("type", "") == "end" && r.contains("error")) last_error = r.value("error", "");
  }
  return {{"id", id},
          {"state", name_of(state_from_journal(records))},
          {"progress",
           {{"done", done}, {"total", run.is_object() ? run.value("total_positions", 0) : 0}}},
          {"current_step", nullptr},
          {"eta_s", nullptr},
          {"last_error", last_error.empty() ? json(nullptr) : json(last_error)},
          {"started", run.is_object() ? run.value("started", "") : ""},
          {"ended", run.is_object() ? run.value("ended", "") : ""}};
}

ApiResult Manager::list_runs() const {
  std::lock_guard lock(mutex_);
  std::vector<std::string> ids;
  for (const auto& entry : fs::directory_iterator(options_.data_dir / "runs"))
    if (entry.is_directory()) ids.push_back(entry.path().filename().string());
  std::sort(ids.begin(), ids.end());
  json runs = json::array();
  for (const auto& id : ids) runs.push_back(status_json(id));
  return {200, {{"runs", runs}}};
}

ApiResult Manager::run_status(const std::string& id) const {
  std::lock_guard lock(mutex_);
  return {200, status_json(id)};
}

ApiResult Manager::control(const std::string& id, const std::string& action) {
  std::lock_guard lock(mutex_);
  reap_finished();
  const bool running = campaign_ && campaign_id_ == id;
  if (action == "resume" && !running) {
    if (campaign_) return {409, {{"error", "another campaign is running"}, {"run", campaign_id_}}};
    const RunState state = state_from_journal(read_journal(run_dir(id) / "journal.jsonl").records);
    if (state != RunState::interrupted)
      return {409,
              {{"error", "run " + id + " is " + std::string(name_of(state)) +
                             ", not interrupted or paused"}}};
    return start_campaign(id, true);
  }
  if (!running) return {409, {{"error", "run " + id + " is not running"}}};
  if (action == "pause") {
    campaign_->pause();
    return {202, {{"id", id}, {"requested", "pause"}}};
  }
  if (action == "resume") {
    if (!campaign_->resume()) return {409, {{"error", "run " + id + " is not paused"}}};
    return {202, {{"id", id}, {"requested", "resume"}}};
  }
  if (action == "abort") {
    campaign_->abort();
    return {202, {{"id", id}, {"requested", "abort"}}};
  }
  if (action == "ack") {
    if (!campaign_->acknowledge())
      return {409, {{"error", "run " + id + " is not waiting for an operator"}}};
    return {202, {{"id", id}, {"requested", "ack"}}};
  }
  return {404, {{"error", "unknown action " + action}}};
}

ApiResult Manager::calibration(const std::string& id) const {
  std::lock_guard lock(mutex_);
  if (campaign_ && campaign_id_ == id) {
    const RunSnapshot s = campaign_->snapshot();
    if (!s.calibration.is_null()) return {200, s.calibration};
  }
  const auto text = slurp(run_dir(id) / "calibration.json");
  if (!text)
    return {404, {{"error", "run " + id + " has no calibration yet: no sweep has completed"}}};
  return {200, jsonio::parse(*text)};
}

std::optional<std::string> Manager::run_file(const std::string& id, const std::string& name) const {
  std::lock_guard lock(mutex_);
  if (name == "report.html" && !fs::exists(run_dir(id) / name)) {
    // A running campaign writes its report at the end: make one now from what there is.
    const auto csv = slurp(run_dir(id) / "readings.csv").value_or("");
    const json run = jsonio::parse_or_discarded(slurp(run_dir(id) / "run.json").value_or("{}"));
    const auto records = read_journal(run_dir(id) / "journal.jsonl").records;
    return report_html(run, csv, csv.empty() ? std::nullopt : calibrate_readings_csv(csv), records);
  }
  return slurp(run_dir(id) / name);
}

ApiResult Manager::bench_status() const {
  json instruments = json::array();
  for (const InstrumentStatus& s : io_->status())
    instruments.push_back(
        {{"name", s.name},
         {"kind", s.kind},
         {"endpoint", s.endpoint},
         {"identity", s.identity},
         {"connected", s.connected},
         {"position_deg", s.position_deg ? json(*s.position_deg) : json(nullptr)},
         {"channel", s.channel.empty() ? json(nullptr) : json(s.channel)},
         {"last_error", s.last_error.empty() ? json(nullptr) : json(s.last_error)}});
  std::lock_guard lock(mutex_);
  return {200,
          {{"name", bench_.name},
           {"instruments", instruments},
           {"campaign", campaign_ ? json(campaign_id_) : json(nullptr)}}};
}

void Manager::shut_down() {
  std::lock_guard lock(mutex_);
  if (campaign_) campaign_->shut_down();
}

void Manager::wait_idle() {
  std::unique_ptr<Campaign> c;
  {
    std::lock_guard lock(mutex_);
    c = std::move(campaign_);
    campaign_id_.clear();
  }
  if (c) c->join();
}

}  // namespace calbench::daemon
