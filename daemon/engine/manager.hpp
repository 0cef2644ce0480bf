// The daemon's core: the bench, the runs in the data directory, at most one campaign at a time,
// the queue of runs waiting for the bench. The HTTP API is a thin layer over this class.
//
// Locking: mutex_ guards the campaign slot, the queue and the probe, and is only ever held for
// short, bounded work (no sequence parsing or planning, no journal reading): every request can
// be answered while a big plan is built or the runs are listed. Run summaries have their own
// lock (run_summaries.hpp).
//
// The source is split by concern: manager.cpp (the slot, status, control, files, the probe),
// manager_submit.cpp, manager_queue.cpp, manager_resume.cpp (operator's and automatic resumes).
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>

#include "calbench/instruments/bench_config.hpp"
#include "calbench/records/run_info.hpp"
#include "run_summaries.hpp"

namespace calbench::sequences {
struct Sequence;
}

namespace calbench::store {
class RecordStore;
}

namespace calbench::daemon {

class BenchIo;
class Campaign;
class EventBus;
class RunStoreWriter;
struct Plan;

struct ApiResult {
  int status = 200;
  nlohmann::json body;
  // When set, the body as compact JSON text instead (a running campaign's calibration, which
  // is not made a tree to be answered).
  std::shared_ptr<const std::string> text = nullptr;
};

struct ManagerOptions {
  std::filesystem::path data_dir;
  std::string software_version;
  std::string bench_text;  // the bench config as given, for run.json (secrets are redacted)
  // GET /api/v1/bench probes the idle bench at most this often.
  std::chrono::milliseconds probe_interval{1000};
  // How long GET /api/v1/bench waits for a probe in progress before answering what it has.
  std::chrono::milliseconds probe_wait{5000};
  // Turns a valid sequence into a plan; make_plan unless a test substitutes it.
  std::function<Plan(const sequences::Sequence&, const instruments::BenchConfig&)> planner{};
  // POST /api/v1/runs with "queue": true waits here while the bench is busy; beyond, 409.
  std::size_t max_queued = 32;
  // Called from the engine's own loop (CampaignOptions' heartbeat), and once as each campaign
  // starts: calbenchd's systemd watchdog. Must be cheap and never block.
  std::function<void()> heartbeat{};
  // The engine's heartbeat while it waits (CampaignOptions::heartbeat_interval_s): calbenchd
  // makes it a fraction of WatchdogSec.
  double heartbeat_interval_s = 1.0;
  // systemd's WatchdogSec (0: no watchdog): a run one of whose instrument calls can last that
  // long is refused at submission (watchdog_check.hpp).
  double watchdog_s = 0;
  // At construction, the run that held the bench when the previous daemon died (docs/operations.md
  // "Automatic resume after a crash") is resumed, at most this many times in a row without an
  // operator's resume in between; 0: never (calbenchd --no-auto-resume).
  int max_auto_resumes = 3;
  // Where GET /api/v1/bench looks for the machine's serial ports (a test points it elsewhere).
  std::filesystem::path serial_by_id_dir = "/dev/serial/by-id";
  // Where the run records go (store::open_record_store's location): calbenchd's --store, else
  // the bench config's `store`; empty: DATA/records.sqlite. A relative SQLite path is under
  // the data directory.
  std::string store_location{};
  // The record store's writer waits at most this long between two attempts while the database
  // does not answer (store_sink.hpp).
  double store_retry_max_s = 10;
};

// Bench config text for run.json: the JSON with the value of every key that names a secret
// (token, password, secret, in any case, anywhere in the document) replaced by "<redacted>".
// Text that is not JSON gives null.
nlohmann::json redacted_config(const std::string& config_text);

// What the manager found at start-up of the run that held the bench when the previous daemon
// ended (DATA/current-run), and what it did with it.
struct AutoResumeReport {
  std::string run;  // empty: no run held the bench
  bool resumed = false;
  int attempt = 0;  // the automatic resume's number, 1 to max_attempts, when resumed
  int max_attempts = 0;
  std::string reason;  // why it was not resumed
};

class Manager {
 public:
  // Starts a probe of the bench in the background (GET /api/v1/bench has something to show
  // before the first run).
  Manager(instruments::BenchConfig bench, ManagerOptions options, std::unique_ptr<BenchIo> io,
          EventBus& events);
  ~Manager();

  // 201 {id}, 400 {errors}, 409 busy (checked before the body is parsed), 503 shutting down.
  // A body with "queue": true beside the sequence's keys is queued while the bench is busy:
  // 202 {id, queued: true, queue_position}; queued runs start in order when the bench frees.
  ApiResult submit(const std::string& body);
  ApiResult list_runs() const;
  ApiResult run_status(const std::string& id) const;
  // pause|resume|abort|ack; 409 {error, damaged} for a damaged run, 503 shutting down.
  ApiResult control(const std::string& id, const std::string& action);
  ApiResult calibration(const std::string& id) const;
  // Contents of a run's file (readings.csv, report.html); nullopt when there is none.
  std::optional<std::string> run_file(const std::string& id, const std::string& name) const;
  // readings.csv's rows as JSON (readings_json.hpp): 200 {"readings": [...]}, 404 when the run
  // has no readings yet.
  ApiResult readings(const std::string& id) const;
  ApiResult bench_status();

  // SIGTERM: from now on every mutating request answers 503; the campaign finishes its
  // position, parks, stays resumable. Returns at once.
  void shut_down();
  // Until no campaign and no probe runs. The campaign stays in its slot until it has ended,
  // so nothing else can start on the bench in the meantime.
  void wait_idle();
  bool valid_run_id(const std::string& id) const;

  // How many times a run's files were read and summarised (the cache's misses).
  std::size_t summaries_computed() const;
  // True while a campaign holds the bench (the watchdog then wants the engine's heartbeat).
  bool campaign_running() const;
  // The queued runs' ids, first to start first.
  std::vector<std::string> queued() const;
  // POST /api/v1/runs/{id}/move {"queue_position": N}: the queued run to place N (0 next), the
  // order kept on the disk (manager_queue.cpp); 409 for a run that is not queued.
  ApiResult move_queued(const std::string& id, const std::string& body);
  // Set once by the constructor.
  const AutoResumeReport& auto_resume_report() const { return auto_resume_; }
  // Set once by the constructor: the runs the previous daemon had taken from the queue (or
  // accepted on a free bench) but died under before their journal held a record. Nothing was
  // measured; each waits in the queue again, at its first place.
  const std::vector<std::string>& requeued_at_start() const { return requeued_at_start_; }
  // The lab's record store this bench records its runs to (DUTs, assets, certificates, the
  // runs' records), opened at construction; shared with whoever reads or adds to it (the
  // records' API). Null while the database cannot be reached (a server that is away): the
  // next call tries again. Safe from any thread.
  std::shared_ptr<store::RecordStore> record_store() const;
  // The writer that records this bench's runs to the store (what waits, what was recorded).
  const RunStoreWriter& store_writer() const { return *store_writer_; }

 private:
  struct Prepared;
  class StartingGuard;
  struct Queued {
    std::string id;
    std::size_t total = 0;
    std::string queued_at;
    std::shared_ptr<Prepared> prepared;
  };
  // A request's body split into the sequence's text and its "queue" key.
  struct Submission {
    std::string sequence_text;
    bool queue = false;
    bool equipment_override = false;  // the request's "equipment_override"
  };

  std::filesystem::path run_dir(const std::string& id) const;
  nlohmann::json live_status(const std::string& id, const Campaign& c, int auto_resumes) const;
  std::shared_ptr<Campaign> running(const std::string& id, int* auto_resumes = nullptr) const;
  void join_campaign(const std::shared_ptr<Campaign>& c);

  // --- the campaign slot (manager.cpp), with mutex_ held -----------------------------------
  std::optional<ApiResult> refuse_start_locked() const;  // 503 closing, 409 busy
  void reap_finished_locked();
  // auto_resume: this automatic resume's number (0: started or resumed by a request).
  void start_campaign_locked(const std::string& id, Prepared prepared, bool resume,
                             int auto_resume = 0);
  // Empties the campaign slot (the campaign has ended) and DATA/current-run with it.
  void clear_campaign_locked();

  // --- the bench probe (manager.cpp) --------------------------------------------------------
  // Starts a probe on its own thread unless one runs or the bench is taken; mutex_ held.
  void start_probe_locked();

  // --- submission (manager_submit.cpp) ------------------------------------------------------
  // The body's sequence text and "queue"; a 400 when "queue" is not a boolean.
  static std::optional<ApiResult> split_submission(const std::string& body, Submission& out);
  // Parsed, planned and checked against the watchdog; a 400 with the errors otherwise.
  std::optional<ApiResult> prepare(const std::string& sequence_text, Prepared& out) const;
  // With mutex_ held: the new run, created on the disk and queued (202) or started (201).
  // --- the record store (manager_records.cpp) ----------------------------------------------
  // Without mutex_: the bench's reference equipment against the store's assets (unknown,
  // past due without an override: 400) and the sequence's DUT (unknown without `register`:
  // 400; registered here otherwise); 503 when the store cannot be reached. Sets
  // info.equipment to what was checked.
  std::optional<ApiResult> check_records(const sequences::Sequence& sequence, bool request_override,
                                         records::RunInfo& info) const;
  ApiResult enqueue_locked(const std::string& id, records::RunInfo info, Prepared prepared,
                           nlohmann::json submitted);
  ApiResult start_submitted_locked(std::unique_lock<std::mutex>& lock, const std::string& id,
                                   records::RunInfo info, Prepared prepared,
                                   const nlohmann::json& submitted);

  // --- the queue (manager_queue.cpp), with mutex_ held --------------------------------------
  nlohmann::json queued_status_locked(std::size_t place) const;
  nlohmann::json queue_json_locked() const;
  void publish_queue_locked();
  // Starts the first queued run on the free bench (waits for a probe in progress).
  void start_queued_locked(std::unique_lock<std::mutex>& lock);
  // The queued runs a previous daemon left (run.json state "queued"), back in their order.
  void reload_queue();
  // Joins each campaign as it ends and starts the next queued run.
  void dispatch();
  // Aborting a queued run: it never ran, and nothing of it is kept.
  ApiResult remove_queued_locked(std::deque<Queued>::iterator queued);

  // --- resuming (manager_resume.cpp) --------------------------------------------------------
  // DATA/current-run: which run holds the bench, and whether SIGTERM is stopping it.
  std::filesystem::path current_run_path() const;
  void mark_current_run(const std::string& id, const char* state) const;
  // The constructor's: resumes the run a daemon that died left on the bench.
  void auto_resume_at_start();
  // The run's sequence parsed and planned again for a resume; nullopt with `error` set.
  std::optional<Prepared> prepare_resume(const std::string& id, ApiResult& error) const;
  ApiResult resume_run(const std::string& id);
  // POST .../{action} to the running campaign.
  static ApiResult control_running(Campaign& c, const std::string& id, const std::string& action);

  instruments::BenchConfig bench_;
  ManagerOptions options_;
  std::unique_ptr<BenchIo> io_;
  EventBus& events_;
  RunSummaries summaries_;
  std::shared_ptr<RunStoreWriter> store_writer_;  // shared with each run's StoreSink

  mutable std::mutex mutex_;
  std::condition_variable probe_done_;
  bool closing_ = false;
  bool starting_ = false;  // a submit or resume holds the bench while it parses and plans
  std::shared_ptr<Campaign> campaign_;
  std::string campaign_id_;
  int campaign_auto_resumes_ = 0;  // run.json's auto_resumes of the campaign
  AutoResumeReport auto_resume_;
  std::vector<std::string> requeued_at_start_;
  bool probing_ = false;
  std::optional<std::chrono::steady_clock::time_point> last_probe_start_;
  std::string last_probe_end_;  // ISO time, empty before the first probe ended
  std::thread probe_thread_;
  std::deque<Queued> queue_;
  std::condition_variable dispatch_;  // with mutex_: a campaign, a queued run, or closing
  std::thread dispatcher_;

  std::mutex join_mutex_;  // std::thread::join from two threads at once is undefined
};

}  // namespace calbench::daemon
