#include "campaign.hpp"

#include <sys/prctl.h>

#include <cmath>

#include "bench_io.hpp"
#include "bench_setup.hpp"
#include "campaign_retry.hpp"

namespace calbench::daemon {

using campaign_detail::degrees_text;
using campaign_detail::Stop;

namespace {

double unix_now_s() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

}  // namespace

Campaign::Campaign(std::string id, sequences::Sequence sequence, Plan plan,
                   instruments::BenchConfig bench, BenchIo& io, RunRecording recording,
                   CampaignOptions options, bool resume)
    : id_(std::move(id)),
      sequence_(std::move(sequence)),
      plan_(std::move(plan)),
      bench_(std::move(bench)),
      io_(io),
      recorder_(std::move(recording.recorder)),
      status_(std::move(recording.status)),
      options_(std::move(options)),
      resume_(resume) {
  run_start_unix_s_ = recorder_->started_unix_s().value_or(unix_now_s());
}

Campaign::~Campaign() {
  abort();
  join();
}

void Campaign::start() {
  thread_ = std::thread([this] { run(); });
}

void Campaign::join() {
  if (thread_.joinable()) thread_.join();
}

bool Campaign::pause() {
  std::lock_guard lock(mutex_);
  if (pause_requested_) return false;
  if (!finished_) pause_requested_ = true;
  return true;
}

template <class Change>
bool Campaign::wake_engine_if(const bool& pending, Change&& change) {
  std::lock_guard lock(mutex_);
  if (!pending) return false;
  change();
  wake_.notify_all();
  return true;
}

bool Campaign::resume() {
  return wake_engine_if(pause_requested_, [&] { pause_requested_ = false; });
}

void Campaign::abort() {
  {
    std::lock_guard lock(mutex_);
    if (finished_) return;
    abort_requested_ = true;
  }
  io_.request_abort();
  wake_.notify_all();
}

bool Campaign::acknowledge() {
  return wake_engine_if(ack_pending_, [&] { acked_ = true; });
}

void Campaign::shut_down() {
  static constexpr bool always = true;
  wake_engine_if(always, [&] { shutdown_requested_ = true; });
}

void Campaign::announce_moving() {
  if (!moving_once_commanded_) return;
  moving_once_commanded_ = false;
  set_state(RunState::moving);
}

void Campaign::journal(records::Body body) {
  announce_moving();  // what came before this record, first
  recorder_->record(std::move(body));
}

void Campaign::set_state(RunState state) {
  announce_moving();
  if (state_ == state) return;
  state_ = state;
  // The step it happens in (index in "steps"): the CLI's progress line shows it.
  recorder_->live(
      records::StateEvent{id_, std::string(name_of(state)), current_step_, std::nullopt});
}

void Campaign::execute_action(const PlannedAction& a) {
  current_step_ = a.step;
  start_budget();
  switch (a.kind) {
    case PlannedAction::Kind::home:
      set_state(RunState::homing);
      for (const PlannedTarget& t : plan_.targets_of(a)) {
        check_stop();
        home_stage(stage_name(bench_, t.stage), nullptr);
      }
      break;
    case PlannedAction::Kind::move:
    case PlannedAction::Kind::park:
      move_stages(plan_.targets_of(a), nullptr);
      break;
    case PlannedAction::Kind::measure:
      measure_position(plan_.position_of(a));
      break;
    case PlannedAction::Kind::prompt:
      await_operator(a);
      break;
  }
}

void Campaign::execute() {
  // On resume, everything up to the last action already done is behind us: a measured position
  // or an acknowledged prompt. Later actions run as planned; each position carries all its
  // stage targets, so skipped moves cannot leave a stage elsewhere.
  std::size_t first = 0;
  if (resume_) {
    for (std::size_t i = 0; i < plan_.actions.size(); ++i) {
      const PlannedAction& a = plan_.actions[i];
      const bool done =
          (a.kind == PlannedAction::Kind::measure && is_measured(plan_.position_of(a).index)) ||
          (a.kind == PlannedAction::Kind::prompt && recorder_->is_acknowledged(a.step));
      if (done) first = i + 1;
    }
    set_state(RunState::homing);
    start_budget();
    for (const auto& stage : bench_.stages) home_stage(stage.name, nullptr);
  }
  for (std::size_t i = first; i < plan_.actions.size(); ++i) {
    const PlannedAction& a = plan_.actions[i];
    if (a.kind == PlannedAction::Kind::measure && is_measured(plan_.position_of(a).index)) continue;
    wait_while_paused();
    {
      std::lock_guard lock(mutex_);
      if (shutdown_requested_) throw Stop{RunState::interrupted};
    }
    check_stop();
    next_action_ = nullptr;
    for (std::size_t j = i + 1; j < plan_.actions.size() && !next_action_; ++j) {
      const PlannedAction& n = plan_.actions[j];
      if (!(n.kind == PlannedAction::Kind::measure && is_measured(plan_.position_of(n).index)))
        next_action_ = &n;
    }
    execute_action(a);
  }
  next_action_ = nullptr;
}

std::vector<ChannelReading> Campaign::measure_channels(const PlannedPosition& p) {
  // Equal samples are no evidence of a lost INIT (a noise-free channel that does not change
  // within a sweep reads the same every time): the driver detects a lost trigger by protocol.
  // "measuring" once the meters integrate, and what waited for a busy bench goes then; a fault
  // before that (its retries, their backoff) is the measurement's too.
  const auto measuring = [this](auto&& call) {
    try {
      return call();
    } catch (const BenchFault&) {
      set_state(RunState::measuring);
      throw;
    }
  };
  with_retry("configure", &p,
             [&] { measuring([&] { io_.configure_meters(sequence_.meter, p.samples); }); });
  return with_retry("measure", &p, [&] {
    std::vector<ChannelReading> r = measuring([&] {
      return io_.measure(p.channels.to_vector(), next_first_leg(), [this] {
        set_state(RunState::measuring);
        recorder_->bench_busy();
      });
    });
    // Every reading above range once may be a glitch; three times, the range is too small.
    for (const ChannelReading& c : r)
      if (c.samples_v.empty())
        throw BenchFault(
            c.meter +
                ": every reading above range (9.9E37): the range is too small for this output",
            c.meter, "READ?", true);
    return r;
  });
}

// The reading record of a position from where the stages are and what the meters read; the
// overloads among them are journaled on the way.
records::Reading Campaign::reading_of(const PlannedPosition& p,
                                      std::vector<ChannelReading> readings) {
  const auto at = [&](const std::string& stage) {
    const auto found = measured_deg_.find(stage);
    return found == measured_deg_.end() ? 0.0 : found->second;
  };
  const double sweep = at(bench_.sweep_stage().name);
  const instruments::StageConfig* index_stage = bench_.index_stage();
  const double index = index_stage ? at(index_stage->name) : 0.0;
  records::Reading record;
  record.step = p.step;
  record.position = p.index;
  record.axis = p.axis();
  record.angle_deg = p.angle_deg();
  record.dwell = p.dwell;
  record.commanded_deg = {p.stage_deg.empty() ? 0.0 : p.stage_deg[0].deg,
                          p.stage_deg.size() > 1 ? p.stage_deg[1].deg : 0.0};
  record.measured_deg = {sweep, index};
  record.tolerance_deg = tolerance_deg(bench_.sweep_stage().name);
  record.f_g = bench_.specific_force_g(sweep, index);
  for (ChannelReading& r : readings) {
    if (r.overloads > 0)
      journal(records::Overload{
          p.step, p.index, r.meter, r.overloads,
          std::to_string(r.overloads) + " overload reading(s) (9.9E37): above range"});
    // A reference channel (ref_x..) is journaled beside the sum, for the noise gain.
    (r.reference ? record.reference_channels
                 : record.channels)[std::size_t(calibration::index_of(r.channel))] =
        records::ChannelSamples{r.meter, std::move(r.samples_v), r.overloads};
  }
  return record;
}

void Campaign::measure_position(const PlannedPosition& p) {
  beat();
  record_conditions(p, true);
  move_stages(p.stage_deg, &p);
  std::vector<ChannelReading> readings = measure_channels(p);
  // A reading is journaled only at the angles commanded: every stage within its tolerance.
  for (const PlannedTarget& t : p.stage_deg) {
    const std::string& stage = stage_name(bench_, t.stage);
    const double deg = t.deg;
    const auto at = measured_deg_.find(stage);
    const auto target = commanded_deg_.find(stage);
    if (at == measured_deg_.end() || target == commanded_deg_.end() ||
        std::fabs(target->second - deg) > 1e-9 ||
        !(std::fabs(at->second - deg) <= tolerance_deg(stage)))
      throw BenchFault(stage + ": not at the commanded " + degrees_text(deg) +
                           " when measuring position " + std::to_string(p.index) +
                           ": the reading is not journaled",
                       stage, "move to " + degrees_text(deg), false);
  }
  records::Reading record = reading_of(p, std::move(readings));
  record.time_s = unix_now_s() - run_start_unix_s_;
  // On disk before the next reading is journaled and before anything reports it; its fdatasync
  // runs while the next move is commanded (RunRecorder).
  // A sweep's last conditions go first, so that its calibration (queued by the reading) has
  // them; a reading the meters made is journaled whatever the sensor does.
  try {
    record_conditions(p, false);
  } catch (...) {
    journal(std::move(record));
    throw;
  }
  journal(std::move(record));
  ++measured_this_session_;
  const std::size_t done = recorder_->measured_count();
  const std::size_t total = plan_.positions.size();
  const double elapsed =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
  recorder_->live(records::ProgressEvent{
      id_, done, total, p.step,
      elapsed / double(measured_this_session_) * double(total - std::min(done, total))});
}

// The run's files and its journal agree after any I/O error: the sinks write their files, the
// end record is written last, and when even it cannot be written the run is interrupted
// (resumable), in memory as on disk.
void Campaign::finish(RunState state, std::string error) {
  RunEnding asked;
  asked.state = state;
  asked.error = std::move(error);
  asked.beat = options_.heartbeat;
  asked.beat_interval_s = options_.heartbeat_interval_s;
  const RunEnding ending = recorder_->end(std::move(asked));
  {
    std::lock_guard lock(mutex_);
    finished_ = true;
  }
  recorder_->live(
      records::StateEvent{id_, std::string(name_of(ending.state)), std::nullopt, ending.error});
}

void Campaign::run() {
  // The engine's timed waits (a settle, a stage's status read at a motion's expected end) wake
  // at their deadline rather than after a thread's default timer slack.
  ::prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);
  started_ = std::chrono::steady_clock::now();
  RunState final_state = RunState::completed;
  std::string error;
  try {
    if (resume_) {
      journal(records::Resumed{recorder_->measured_count(), plan_.positions.size(),
                               bench_setup_of(bench_, sequence_)});
    } else {
      run_start_unix_s_ = unix_now_s();
      journal(records::Start{id_, run_start_unix_s_, plan_.positions.size(),
                             options_.software_version, bench_setup_of(bench_, sequence_)});
    }
    io_.clear_abort();
    set_state(RunState::homing);
    // Opening re-checks every instrument (a resumed failed run too).
    start_budget();
    with_retry("open", nullptr, [&] { io_.open(); });
    for (const auto& stage : bench_.stages) apply_motion(stage.name);
    recorder_->instruments_opened(io_.identities());
    execute();
  } catch (const Stop& s) {
    final_state = s.state;
  } catch (const BenchAborted&) {
    final_state = RunState::aborted;
  } catch (const BenchFault& f) {
    final_state = RunState::failed;
    // The instrument, the command and the first error.
    error = f.instrument().empty()
                ? f.what()
                : f.instrument() + (f.command().empty() ? "" : " (" + f.command() + ")") + ": " +
                      f.what();
  } catch (const JournalBroken& j) {
    // Nothing more can be journaled: the run ends where its journal ends, resumable.
    final_state = RunState::interrupted;
    error = "cannot write the journal (" + j.error + "): the run stays resumable";
  } catch (const std::exception& e) {
    final_state = RunState::failed;
    error = e.what();
  }
  {
    std::lock_guard lock(mutex_);
    if (abort_requested_ && final_state == RunState::failed) final_state = RunState::aborted;
  }
  if (final_state == RunState::aborted || final_state == RunState::failed) io_.stop_all();
  if (final_state == RunState::interrupted) {
    // SIGTERM: park the stages, so that the bench is left safe, and stay resumable.
    try {
      io_.clear_abort();
      for (const auto& stage : bench_.stages) io_.move(stage.name, 0.0);
    } catch (const std::exception& e) {
      error += (error.empty() ? "" : "; ") + std::string("park on shutdown failed: ") + e.what();
    }
  }
  try {
    try {
      announce_moving();  // a move that was never commanded
    } catch (const std::exception& e) {
      if (final_state == RunState::completed) final_state = RunState::failed;
      error += (error.empty() ? "" : "; ") + std::string(e.what());
    }
    finish(final_state, error);
  } catch (const std::exception& e) {
    // Every sink's failure is the ending's; this is the last resort (bad_alloc and the like).
    const std::string why = std::string("cannot end the run: ") + e.what();
    const RunState on_disk = recorder_->state_on_disk();
    {
      std::lock_guard lock(mutex_);
      finished_ = true;
    }
    try {
      recorder_->live(records::StateEvent{id_, std::string(name_of(on_disk)), std::nullopt, why});
    } catch (const std::exception&) {
    }
  }
  io_.close();
}

}  // namespace calbench::daemon
