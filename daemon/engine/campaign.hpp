// One calibration campaign on the bench: executes a plan (sequencing, motion, the bounded retry)
// and hands every record and live event to the run's recorder, which journals them and hands
// them to its sinks (run/run_recorder.hpp); the engine knows no sink. Runs on its own thread;
// the API thread talks to it through pause/resume/abort/ack and snapshot(), never through the
// instruments.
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
#include "run/live_status.hpp"
#include "run/run_recording.hpp"
#include "run/run_state.hpp"

namespace calbench::daemon {

class BenchFault;
class BenchIo;
struct ChannelReading;
struct StageTarget;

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
  // resume: continue the run whose journal `recording` was made for (homing first).
  Campaign(std::string id, sequences::Sequence sequence, Plan plan, instruments::BenchConfig bench,
           BenchIo& io, RunRecording recording, CampaignOptions options, bool resume);
  ~Campaign();

  void start();
  void join();
  bool pause();   // false when it is paused already (or a pause is requested)
  bool resume();  // false when not paused
  void abort();
  bool acknowledge();  // false when no prompt is waiting
  // SIGTERM: finish the position, journal, park, stop; the run stays resumable.
  void shut_down();

  // What the run's live status (a sink of its recorder) shows.
  RunSnapshot snapshot() const { return status_->snapshot(); }
  // The same without the calibration, for the status answers.
  RunProgress progress() const { return status_->progress(); }
  bool finished() const { return status_->finished(); }  // its final state is in snapshot()

 private:
  void run();
  void execute();
  void execute_action(const PlannedAction& action);
  void measure_position(const PlannedPosition& position);
  std::vector<ChannelReading> measure_channels(const PlannedPosition& position);
  records::Reading reading_of(const PlannedPosition& position,
                              std::vector<ChannelReading> readings);
  void await_operator(const PlannedAction& action);
  // The environment sensor's conditions record (campaign_environment.cpp): read at the start
  // and the end of every sweep and every read_every_positions positions, journaled; a bench
  // without a sensor reads nothing. `before`: the position is about to be measured (else the
  // meters have measured it and its reading is journaled next).
  void record_conditions(const PlannedPosition& position, bool before);
  void move_stages(const StageTargets& targets, const PlannedPosition* position);
  // The stages of `targets` that must move (not already at the very target commanded).
  StageTargets moves_needed(const StageTargets& targets) const;
  // The next action's first leg, for the bench to preload ahead of the move.
  std::vector<StageTarget> next_first_leg() const;
  void home_stage(const std::string& stage, const PlannedPosition* position);
  void set_state(RunState state);
  void wait_while_paused();
  void interruptible_wait(double seconds);
  // Waits on wake_ until `done` or `until`, calling the heartbeat every interval meanwhile.
  template <class Done>
  void wait_beating(std::unique_lock<std::mutex>& lock,
                    std::optional<std::chrono::steady_clock::time_point> until, Done done);
  void beat();
  void check_stop();
  // Hands the record to the recorder (journaled, then its sinks); a "moving" still to be
  // announced goes first.
  void journal(records::Body body);
  void announce_moving();
  bool is_measured(std::size_t position) const { return recorder_->is_measured(position); }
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
  const sequences::Sequence sequence_;
  const Plan plan_;
  const instruments::BenchConfig bench_;
  BenchIo& io_;
  const std::unique_ptr<RunRecorder> recorder_;
  const std::shared_ptr<const LiveStatus> status_;
  const CampaignOptions options_;
  const bool resume_;
  std::map<std::string, double> measured_deg_;   // where each stage said it arrived
  std::map<std::string, double> commanded_deg_;  // the target it arrived at (erased on a fault)
  const PlannedAction* next_action_ = nullptr;   // the one after the action under way
  // The engine's thread's own: the state announced last and the step under way.
  RunState state_ = RunState::idle;
  std::optional<std::size_t> current_step_;
  bool moving_once_commanded_ = false;  // "moving" is announced once the drives are commanded
  std::chrono::steady_clock::time_point budget_deadline_;
  std::chrono::steady_clock::time_point started_;
  double run_start_unix_s_ = 0;  // the run's first start: every reading's time_s counts from it
  std::size_t measured_this_session_ = 0;
  std::thread thread_;

  // Under mutex_: when `pending` holds, change() and wake the engine's waits; whether it held.
  template <class Change>
  bool wake_engine_if(const bool& pending, Change&& change);

  mutable std::mutex mutex_;
  std::condition_variable wake_;
  bool pause_requested_ = false;
  bool abort_requested_ = false;
  bool shutdown_requested_ = false;
  bool ack_pending_ = false;
  bool acked_ = false;
  bool finished_ = false;
};

}  // namespace calbench::daemon
