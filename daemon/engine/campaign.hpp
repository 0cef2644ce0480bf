// One calibration campaign on the bench: executes a plan, journals every position, hands each
// completed sweep to the calibration module. Runs on its own thread; the API thread talks to it
// through pause/resume/abort/ack and snapshot(), never through the instruments.
#pragma once

#include <chrono>
#include <condition_variable>
#include <filesystem>
#include <functional>
#include <map>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <set>
#include <string>
#include <thread>

#include "calbench/instruments/bench_config.hpp"
#include "calbench/records/records.hpp"
#include "calbench/sequences/sequence.hpp"
#include "plan.hpp"

namespace calbench::records {
class JournalWriter;
}

namespace calbench::daemon {

class BenchFault;
class BenchIo;
struct StageTarget;
class DerivedWorker;
class EventBus;
struct SweepCalibration;

enum class RunState {
  idle,
  homing,
  moving,
  settling,
  measuring,
  paused,
  waiting_for_operator,
  completed,
  aborted,
  failed,
  interrupted
};
std::string_view name_of(RunState state);
bool is_terminal(RunState state);

// What a status answer needs: small, copied at every GET /api/v1/runs.
struct RunProgress {
  std::string id;
  RunState state = RunState::idle;
  std::size_t done = 0;
  std::size_t total = 0;
  std::optional<std::size_t> current_step;
  std::string current_step_type;
  std::optional<double> eta_s;
  std::string last_error;
  std::string prompt;
};

// With the latest calibration (null before the first completed sweep) as its compact JSON
// text, shared with the event that announced it: it grows with the run (0.34 MB at 3240
// positions, some 2 MB as a tree), and is never held as a tree by the engine.
struct RunSnapshot : RunProgress {
  std::shared_ptr<const std::string> calibration;
  nlohmann::json calibration_json() const;  // parsed; null when there is none
};

// The bounded retry of every instrument exchange (open, configure, measure, move, home).
struct CampaignOptions {
  // Failed attempts of one exchange before the run fails (a refused connection while the
  // instrument is being reconnected does not count: it is bounded by the budget instead).
  int max_attempts = 3;
  std::string software_version;
  double backoff_initial_s = 0.05;  // real seconds before the first reconnect, then doubling
  double backoff_max_s = 2.0;
  double retry_budget_s = 30.0;  // total waiting per position (or per action), real seconds
  // Called from the engine's thread at least once per position, and every heartbeat_interval_s
  // while it waits (pause, operator prompt, settle, retry backoff): calbenchd feeds systemd's
  // watchdog from it. A single instrument call (a long move) is not interrupted for it.
  std::function<void()> heartbeat{};
  double heartbeat_interval_s = 1.0;
};

class Campaign {
 public:
  // resume: continue the run whose journal is in `run_dir` (homing first).
  Campaign(std::string id, std::filesystem::path run_dir, sequences::Sequence sequence, Plan plan,
           instruments::BenchConfig bench, BenchIo& io, EventBus& events, CampaignOptions options,
           bool resume);
  ~Campaign();

  void start();
  void join();
  void pause();
  bool resume();  // false when not paused
  void abort();
  bool acknowledge();  // false when no prompt is waiting
  // SIGTERM: finish the position, journal, park, stop; the run stays resumable.
  void shut_down();

  RunSnapshot snapshot() const;
  // The same without the calibration, for the status answers: not a copy of the calibration
  // tree at every request of a dashboard that polls.
  RunProgress progress() const;
  bool finished() const;

 private:
  void run();
  void execute();
  void execute_action(const PlannedAction& action);
  void measure_position(const PlannedPosition& position);
  void move_stages(const StageTargets& targets, const PlannedPosition* position);
  // The stages of `targets` that must move (not already at the very target commanded).
  StageTargets moves_needed(const StageTargets& targets) const;
  // The next action's first leg, for the bench to prepare ahead of the move (prepare_moves).
  std::vector<StageTarget> next_first_leg() const;
  void home_stage(const std::string& stage, const PlannedPosition* position);
  void complete_sweeps_up_to(std::size_t position);
  // Journals the sweep calibrations the derived worker has finished, writes calibration.json,
  // publishes them; throws when readings.csv could not be appended (the run's files are broken).
  void take_calibrations(std::vector<SweepCalibration> finished);
  void check_derived_files();
  void set_state(RunState state);
  void wait_while_paused();
  void interruptible_wait(double seconds);
  // Waits on wake_ until `done` or `until`, calling the heartbeat every interval meanwhile.
  template <class Done>
  void wait_beating(std::unique_lock<std::mutex>& lock,
                    std::optional<std::chrono::steady_clock::time_point> until, Done done);
  void beat();
  void check_stop();
  void journal(records::Body body);
  // Appends one record (durable), or marks the journal broken and throws JournalBroken.
  // A sweep_complete without its tree is written with `calibration_text` as its calibration.
  records::Record append_to_journal(records::Body body, std::string_view calibration_text = {});
  // Journals a sweep's end from its calibration's text (null: not computed), which is neither
  // parsed nor copied; the summary takes none of it.
  void journal_sweep_complete(const records::SweepComplete& sweep,
                              const std::shared_ptr<const std::string>& calibration_text);
  records::BenchSetup bench_setup() const;
  bool is_measured(std::size_t position) const { return journaled_.is_measured(position); }
  void finish(RunState state, std::string error);
  double tolerance_deg(const std::string& stage) const;
  void apply_motion(const std::string& stage);

  // The bounded retry: runs `call`; on a retryable BenchFault journals it, waits the backoff
  // (abort and shutdown end the wait at once), recovers the instrument and tries again.
  template <class F>
  auto with_retry(const char* phase, const PlannedPosition* position, F&& call) -> decltype(call());
  void journal_fault(const BenchFault& fault, const char* phase, const PlannedPosition* position,
                     int attempt, double retry_in_s);
  void recover_instrument(const std::string& instrument, const PlannedPosition* position);
  bool backoff_wait(double seconds);  // false when the budget would be overrun
  void start_budget();

  const std::string id_;
  const std::filesystem::path dir_;
  const sequences::Sequence sequence_;
  const Plan plan_;
  const instruments::BenchConfig bench_;
  BenchIo& io_;
  EventBus& events_;
  const CampaignOptions options_;
  const bool resume_;
  std::unique_ptr<records::JournalWriter> journal_;
  // What the journal holds so far (measured positions, acknowledged prompts, the state on
  // disk): a summary, never the records themselves, so a run's memory does not grow with it.
  records::JournalSummary journaled_;
  // readings.csv's rows as the calibration module reads them: the live calibration's input.
  // Reserved for the whole plan, so that appending never moves a row: the sweep calibrations
  // under way share it (each reads the rows before its own) instead of copying it.
  // Packed: 104 bytes a row instead of 208 (0.34 MB less at 3240 positions, all of it at the
  // last sweep's calibration, the daemon's peak).
  std::shared_ptr<std::vector<calibration::PackedReading>> calibration_rows_ =
      std::make_shared<std::vector<calibration::PackedReading>>();
  void add_calibration_row(const records::Reading& reading);
  // readings.csv's appends and the sweep calibrations, off the engine's thread.
  std::unique_ptr<DerivedWorker> derived_;
  // How many rows and positions the latest sweep calibration (snapshot_.calibration, the one
  // copy kept) had: finish() reuses it when nothing was measured after it.
  std::optional<std::pair<std::size_t, std::size_t>> last_calibration_of_;
  std::map<std::string, double> measured_deg_;   // where each stage said it arrived
  std::map<std::string, double> commanded_deg_;  // the target it arrived at (erased on a fault)
  const PlannedAction* next_action_ = nullptr;   // the one after the action under way
  // A position's work after its journal record that need not come before the next move's
  // command (the reading and progress events, readings.csv's row): run by flush_deferred() as
  // soon as the next move is commanded, or before anything else is journaled or published.
  std::vector<std::function<void()>> deferred_;
  void defer(std::function<void()> work) { deferred_.push_back(std::move(work)); }
  void flush_deferred();
  std::chrono::steady_clock::time_point budget_deadline_;
  bool journal_broken_ = false;  // an append failed: nothing more is written to it
  std::chrono::steady_clock::time_point started_;
  double run_start_unix_s_ =
      0;  // the first start of the run: every reading's time_s counts from it
  std::size_t measured_this_session_ = 0;
  std::thread thread_;

  mutable std::mutex mutex_;
  std::condition_variable wake_;
  RunSnapshot snapshot_;
  bool pause_requested_ = false;
  bool abort_requested_ = false;
  bool shutdown_requested_ = false;
  bool ack_pending_ = false;
  bool acked_ = false;
  bool finished_ = false;
};

// The state of a run from its journal alone: the state of the `end` record after the last
// `resumed` one (a resumed failed run is running again, or interrupted), else interrupted.
RunState state_from_journal(const records::JournalSummary& journal);
RunState state_from_journal(const std::vector<records::Record>& records);

}  // namespace calbench::daemon
