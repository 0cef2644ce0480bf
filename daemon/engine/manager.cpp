#include "manager.hpp"

#include <algorithm>
#include <cctype>
#include <fstream>
#include <set>
#include <sstream>

#include "bench_check.hpp"
#include "bench_io.hpp"
#include "calbench/base/files.hpp"
#include "calbench/base/time_text.hpp"
#include "calbench/jsonio/parse.hpp"
#include "campaign.hpp"
#include "event_bus.hpp"
#include "manager_detail.hpp"
#include "readings_json.hpp"
#include "report_from_store.hpp"
#include "run/store_sink.hpp"
#include "run/stored_run.hpp"
#include "run_files.hpp"

namespace calbench::daemon {

namespace fs = std::filesystem;
using manager_detail::shutting_down;
using nlohmann::json;

namespace manager_detail {

std::string now_iso() { return base::iso_utc(std::chrono::system_clock::now(), 6); }

}  // namespace manager_detail

Manager::Manager(instruments::BenchConfig bench, ManagerOptions options,
                 std::unique_ptr<BenchIo> io, EventBus& events)
    : bench_(std::move(bench)),
      options_(std::move(options)),
      io_(std::move(io)),
      events_(events),
      summaries_(options_.data_dir / "runs") {
  if (!options_.planner) options_.planner = make_plan;
  const fs::path runs = options_.data_dir / "runs";
  fs::create_directories(runs);
  fs::permissions(runs, manager_detail::run_dir_perms);
  store_writer_ = open_store_writer(options_.store_location, options_.data_dir, bench_id_of(bench_),
                                    options_.store_retry_max_s);
  // Every run a kill -9 left unrecorded (or recorded as it was before) is recorded again.
  store_writer_->reconcile(runs);
  reload_queue();
  auto_resume_at_start();
  {
    std::lock_guard lock(mutex_);
    start_probe_locked();  // not while the resumed run holds the bench
  }
  dispatcher_ = std::thread([this] { dispatch(); });
}

Manager::~Manager() {
  shut_down();
  wait_idle();
  if (dispatcher_.joinable()) dispatcher_.join();
}

bool Manager::valid_run_id(const std::string& id) const {
  // [0-9A-Za-z][0-9A-Za-z_-]{0,63}, checked by hand: the id comes from the request line.
  if (id.empty() || id.size() > 64 || !std::isalnum(static_cast<unsigned char>(id[0])))
    return false;
  for (const char c : id)
    if (!std::isalnum(static_cast<unsigned char>(c)) && c != '_' && c != '-') return false;
  return fs::is_directory(run_dir(id));
}

fs::path Manager::run_dir(const std::string& id) const { return options_.data_dir / "runs" / id; }

std::size_t Manager::summaries_computed() const { return summaries_.computed(); }

std::shared_ptr<store::RecordStore> Manager::record_store() const { return store_writer_->store(); }

// --- the campaign slot ----------------------------------------------------------------------

void Manager::join_campaign(const std::shared_ptr<Campaign>& c) {
  std::lock_guard lock(join_mutex_);
  c->join();
}

void Manager::reap_finished_locked() {
  if (campaign_ && campaign_->finished()) {
    join_campaign(campaign_);
    clear_campaign_locked();
    dispatch_.notify_all();
  }
}

void Manager::clear_campaign_locked() {
  // Only a campaign that has ended leaves the slot: from here on a daemon that dies finds no
  // run to resume (the run's journal ends with its end or shutdown record anyway).
  std::error_code ec;
  fs::remove(current_run_path(), ec);
  campaign_.reset();
  campaign_id_.clear();
  campaign_auto_resumes_ = 0;
}

std::optional<ApiResult> Manager::refuse_start_locked() const {
  if (closing_) return ApiResult{503, {{"error", shutting_down}}};
  if (campaign_)
    return ApiResult{409,
                     {{"error", "a campaign is running on this bench"}, {"run", campaign_id_}}};
  if (starting_) return ApiResult{409, {{"error", "a campaign is being started on this bench"}}};
  // The queue goes first: a run that asks for the bench now does not overtake it.
  if (!queue_.empty())
    return ApiResult{
        409,
        {{"error", "runs are queued for this bench (send \"queue\": true to join them)"},
         {"queue", queue_json_locked()}}};
  return std::nullopt;
}

bool Manager::campaign_running() const {
  std::lock_guard lock(mutex_);
  return campaign_ && !campaign_->finished();
}

void Manager::start_campaign_locked(const std::string& id, Prepared prepared, bool resume,
                                    int auto_resume) {
  CampaignOptions campaign_options{3, options_.software_version};
  campaign_options.heartbeat = options_.heartbeat;
  campaign_options.heartbeat_interval_s = options_.heartbeat_interval_s;
  // Before the campaign touches the bench: a daemon that dies from here on leaves this mark,
  // and the next one resumes the run (auto_resume_at_start).
  mark_current_run(id, "running");
  // A new campaign starts its watch afresh: the time since the previous one is no hang.
  if (options_.heartbeat) options_.heartbeat();
  try {
    RunRecording recording = record_run(id, run_dir(id), prepared.sequence, prepared.plan, bench_,
                                        events_, resume, &summaries_, store_writer_);
    campaign_ =
        std::make_shared<Campaign>(id, std::move(prepared.sequence), std::move(prepared.plan),
                                   bench_, *io_, std::move(recording), campaign_options, resume);
  } catch (...) {
    std::error_code ec;
    fs::remove(current_run_path(), ec);  // it never held the bench
    throw;
  }
  campaign_id_ = id;
  campaign_auto_resumes_ = auto_resume;
  const RunProgress s = campaign_->progress();
  json started{{"run", id}, {"resume", resume}, {"done", s.done}, {"total_positions", s.total}};
  if (auto_resume > 0) {
    started["auto_resume"] = auto_resume;
    started["max_auto_resumes"] = options_.max_auto_resumes;
  }
  events_.publish("started", started);
  campaign_->start();
  dispatch_.notify_all();
}

std::shared_ptr<Campaign> Manager::running(const std::string& id, int* auto_resumes) const {
  std::lock_guard lock(mutex_);
  if (!campaign_ || campaign_id_ != id) return nullptr;
  if (auto_resumes) *auto_resumes = campaign_auto_resumes_;
  return campaign_;
}

// --- the bench probe ------------------------------------------------------------------------

void Manager::start_probe_locked() {
  if (probing_ || closing_ || campaign_ || starting_) return;
  // The previous probe thread has ended its work (probing_ is false); only its exit is left.
  if (probe_thread_.joinable()) probe_thread_.join();
  probing_ = true;
  last_probe_start_ = std::chrono::steady_clock::now();
  probe_thread_ = std::thread([this] {
    try {
      io_->probe();
    } catch (...) {
      // probe() reports through status(); nothing may escape this thread.
    }
    std::lock_guard lock(mutex_);
    probing_ = false;
    last_probe_end_ = manager_detail::now_iso();
    probe_done_.notify_all();
  });
}

ApiResult Manager::bench_status() {
  std::string campaign_id;
  std::string probed;
  {
    std::unique_lock lock(mutex_);
    reap_finished_locked();
    // An idle bench is probed on request (at most once per probe_interval); a running campaign
    // keeps status() live itself and is never disturbed.
    const auto now = std::chrono::steady_clock::now();
    if (!last_probe_start_ || now - *last_probe_start_ >= options_.probe_interval)
      start_probe_locked();
    if (probing_) probe_done_.wait_for(lock, options_.probe_wait, [&] { return !probing_; });
    campaign_id = campaign_ ? campaign_id_ : "";
    probed = last_probe_end_;
  }
  // What the daemon itself sees of the serial lines (its user, its devices).
  const auto ports = serial_ports(options_.serial_by_id_dir);
  json out = bench_json(io_->status(), ports, check_bench(bench_, ports));
  out["name"] = bench_.name;
  out["campaign"] = campaign_id.empty() ? json(nullptr) : json(campaign_id);
  out["probed"] = probed.empty() ? json(nullptr) : json(probed);
  return {200, out};
}

// --- status -------------------------------------------------------------------------------

json Manager::live_status(const std::string& id, const Campaign& c, int auto_resumes) const {
  const RunProgress s = c.progress();
  json j{{"id", id},
         {"state", name_of(s.state)},
         {"progress", {{"done", s.done}, {"total", s.total}}},
         {"current_step", s.current_step ? json(*s.current_step) : json(nullptr)},
         {"current_step_type", s.current_step_type},
         {"eta_s", s.eta_s ? json(*s.eta_s) : json(nullptr)},
         {"last_error", s.last_error.empty() ? json(nullptr) : json(s.last_error)}};
  if (!s.prompt.empty()) j["prompt"] = s.prompt;
  if (auto_resumes > 0) j["auto_resumes"] = auto_resumes;
  return j;
}

ApiResult Manager::list_runs() const {
  // Only the names and the running campaign under the lock; the files are read without it.
  std::vector<std::string> ids;
  std::shared_ptr<Campaign> campaign;
  std::string campaign_id;
  int campaign_auto_resumes = 0;
  std::map<std::string, json> queued;
  json queue;
  {
    std::lock_guard lock(mutex_);
    std::error_code ec;
    for (const auto& entry : fs::directory_iterator(options_.data_dir / "runs", ec))
      if (entry.is_directory(ec)) ids.push_back(entry.path().filename().string());
    campaign = campaign_;
    campaign_id = campaign_id_;
    campaign_auto_resumes = campaign_auto_resumes_;
    for (std::size_t k = 0; k < queue_.size(); ++k) queued[queue_[k].id] = queued_status_locked(k);
    queue = queue_json_locked();
  }
  std::sort(ids.begin(), ids.end());
  json runs = json::array();
  for (const auto& id : ids) {
    if (const auto it = queued.find(id); it != queued.end())
      runs.push_back(it->second);
    else
      runs.push_back(campaign && id == campaign_id
                         ? live_status(id, *campaign, campaign_auto_resumes)
                         : summaries_.summary(id));
  }
  return {200, {{"runs", runs}, {"queue", queue}}};
}

ApiResult Manager::run_status(const std::string& id) const {
  int auto_resumes = 0;
  if (const auto c = running(id, &auto_resumes)) return {200, live_status(id, *c, auto_resumes)};
  {
    std::lock_guard lock(mutex_);
    for (std::size_t k = 0; k < queue_.size(); ++k)
      if (queue_[k].id == id) return {200, queued_status_locked(k)};
  }
  return {200, summaries_.summary(id)};
}

// --- control ------------------------------------------------------------------------------

ApiResult Manager::control(const std::string& id, const std::string& action) {
  static const std::set<std::string> actions{"pause", "resume", "abort", "ack"};
  if (!actions.count(action)) return {404, {{"error", "unknown action " + action}}};
  std::shared_ptr<Campaign> c;
  {
    std::lock_guard lock(mutex_);
    if (closing_) return {503, {{"error", shutting_down}}};
    reap_finished_locked();
    const auto queued =
        std::find_if(queue_.begin(), queue_.end(), [&](const Queued& q) { return q.id == id; });
    if (queued != queue_.end()) {
      if (action != "abort")
        return {409,
                {{"error", "run " + id + " is queued (number " +
                               std::to_string(queued - queue_.begin() + 1) +
                               "): it can only be aborted, which removes it"}}};
      return remove_queued_locked(queued);
    }
    if (campaign_ && campaign_id_ == id) {
      c = campaign_;
    } else if (action != "resume") {
      return {409, {{"error", "run " + id + " is not running"}}};
    } else {
      if (campaign_)
        return {409, {{"error", "another campaign is running"}, {"run", campaign_id_}}};
      if (starting_) return {409, {{"error", "a campaign is being started on this bench"}}};
      starting_ = true;
    }
  }
  if (c) return control_running(*c, id, action);
  const StartingGuard release(*this, true);
  return resume_run(id);
}

ApiResult Manager::control_running(Campaign& c, const std::string& id, const std::string& action) {
  if (action == "pause") {
    if (!c.pause())
      return {409, {{"error", "run " + id + " is already paused"}, {"state", "paused"}}};
    return {202, {{"id", id}, {"requested", "pause"}}};
  }
  if (action == "resume") {
    if (!c.resume()) return {409, {{"error", "run " + id + " is not paused"}}};
    return {202, {{"id", id}, {"requested", "resume"}}};
  }
  if (action == "abort") {
    c.abort();
    return {202, {{"id", id}, {"requested", "abort"}}};
  }
  if (!c.acknowledge()) return {409, {{"error", "run " + id + " is not waiting for an operator"}}};
  return {202, {{"id", id}, {"requested", "ack"}}};
}

// --- a run's files --------------------------------------------------------------------------

ApiResult Manager::calibration(const std::string& id) const {
  const auto c = running(id);
  if (c) {
    const RunSnapshot s = c->snapshot();
    if (s.calibration) return {200, nullptr, s.calibration.text};
  } else {
    const json summary = summaries_.summary(id);
    if (summary.contains("damaged"))
      return {409,
              {{"error", "run " + id + " is damaged: " + summary["damaged"].get<std::string>()},
               {"damaged", summary["damaged"]}}};
  }
  const auto text = base::read_file(run_dir(id) / "calibration.json");
  if (!text)
    return {404, {{"error", "run " + id + " has no calibration yet: no sweep has completed"}}};
  json calibration = jsonio::parse_or_discarded(*text);
  if (calibration.is_discarded())
    return {409,
            {{"error", "run " + id + " is damaged: calibration.json is not JSON"},
             {"damaged", "calibration.json is not JSON"}}};
  return {200, calibration};
}

std::optional<std::string> Manager::run_file(const std::string& id, const std::string& name) const {
  const fs::path dir = run_dir(id);
  // A run with an issued certificate in the record store: the page is that certificate.
  if (name == "report.html" && !running(id) && fs::exists(dir / "calibration.json"))
    if (auto page = certificate_report_html(record_store().get(), bench_id_of(bench_), dir))
      return page;
  if (name == "report.html" && !fs::exists(dir / name)) {
    // A running campaign writes its report at the end: make one now from what there is. A
    // damaged run has none.
    if (!running(id) && summaries_.summary(id).contains("damaged")) return std::nullopt;
    try {
      const records::RunInfo info = records::read_run_info(dir / "run.json");
      const json run = records::to_json(info);
      JournalDerived derived = derive_from_journal(
          dir / "journal.jsonl", DeriveOptions{.readings_csv = false, .calibration = false});
      const auto calibration = calibrate_rows(
          derived.calibration_rows, calibration_options_for_run(info, derived.summary.conditions));
      derived.calibration_rows = std::vector<calibration::Reading>();  // freed: `= {}` would not
      const TextSource csv = readings_csv_source(dir / "journal.jsonl", derived);
      std::ostringstream page;
      write_report_html(page, run, csv, calibration ? &*calibration : nullptr,
                        report_data(std::move(derived)));
      return std::move(page).str();
    } catch (const std::exception&) {
      return std::nullopt;
    }
  }
  return base::read_file(dir / name);
}

ApiResult Manager::readings(const std::string& id) const {
  const auto csv = base::read_file(run_dir(id) / "readings.csv");
  if (!csv) return {404, {{"error", "run " + id + " has no readings yet"}}};
  return {200, readings_json(*csv)};
}

// --- shutdown -------------------------------------------------------------------------------

void Manager::shut_down() {
  std::lock_guard lock(mutex_);
  closing_ = true;
  if (campaign_) {
    // An operator's stop: the next daemon does not resume the run by itself.
    try {
      mark_current_run(campaign_id_, "stopping");
    } catch (const std::exception&) {
      // A full disk: the journal's shutdown record still says so once the position is done.
    }
    campaign_->shut_down();
  }
  // Queued runs stay queued on the disk: the next daemon starts them.
  dispatch_.notify_all();
}

void Manager::wait_idle() {
  for (;;) {
    std::shared_ptr<Campaign> c;
    {
      // A queued run about to be started by the dispatcher counts as busy.
      std::unique_lock lock(mutex_);
      dispatch_.wait(lock, [&] { return campaign_ || closing_ || queue_.empty(); });
      c = campaign_;
    }
    if (!c) break;
    // The campaign stays in its slot while it drains (parks): nothing else can take the bench.
    join_campaign(c);
    std::lock_guard lock(mutex_);
    if (campaign_ == c) clear_campaign_locked();
  }
  std::thread probe;
  {
    std::unique_lock lock(mutex_);
    probe_done_.wait(lock, [&] { return !probing_; });
    probe = std::move(probe_thread_);
  }
  if (probe.joinable()) probe.join();
}

}  // namespace calbench::daemon
