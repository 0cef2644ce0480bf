#include "campaign.hpp"

#include <sys/prctl.h>

#include <cmath>
#include <fstream>
#include <iomanip>
#include <ostream>

#include "bench_io.hpp"
#include "calbench/jsonio/parse.hpp"
#include "calbench/records/journal.hpp"
#include "derived_worker.hpp"
#include "event_bus.hpp"
#include "run_files.hpp"

namespace calbench::daemon {

namespace {

using nlohmann::json;

// Thrown inside the engine thread to leave the plan at a safe point.
struct Stop {
  RunState state;
};

// A journal append failed (disk full, I/O error): the run cannot go on.
struct JournalBroken {
  std::string error;
};

// Durations as people read them: "2 s", "0.05 s", "1.5 min".
std::string seconds_text(double s) {
  char buffer[48];
  if (s >= 120)
    std::snprintf(buffer, sizeof buffer, "%.3g min", s / 60);
  else
    std::snprintf(buffer, sizeof buffer, "%.3g s", s);
  return buffer;
}

std::string degrees_text(double d) {
  char buffer[48];
  std::snprintf(buffer, sizeof buffer, "%.4f deg", d);
  return buffer;
}

// Longer than any wait the bench needs; beyond it a wait is "until stopped" (a duration in
// seconds of 1e308 overflows every clock's representation).
constexpr double forever_s = 1e9;

using records::now_iso;

double unix_now_s() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

json read_json_file(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) return json::object();
  try {
    return jsonio::parse(in);
  } catch (...) {
    return json::object();
  }
}

}  // namespace

std::string_view name_of(RunState state) {
  switch (state) {
    case RunState::idle:
      return "idle";
    case RunState::homing:
      return "homing";
    case RunState::moving:
      return "moving";
    case RunState::settling:
      return "settling";
    case RunState::measuring:
      return "measuring";
    case RunState::paused:
      return "paused";
    case RunState::waiting_for_operator:
      return "waiting-for-operator";
    case RunState::completed:
      return "completed";
    case RunState::aborted:
      return "aborted";
    case RunState::failed:
      return "failed";
    case RunState::interrupted:
      return "interrupted";
  }
  return "?";
}

bool is_terminal(RunState s) {
  return s == RunState::completed || s == RunState::aborted || s == RunState::failed;
}

RunState state_from_journal(const records::JournalSummary& journal) {
  // A failed run can be resumed: what ended before its last `resumed` record is history.
  if (journal.end_state == "completed") return RunState::completed;
  if (journal.end_state == "aborted") return RunState::aborted;
  if (journal.end_state == "failed") return RunState::failed;
  return RunState::interrupted;
}

RunState state_from_journal(const std::vector<records::Record>& records) {
  records::JournalSummary summary;
  for (const records::Record& r : records) summary.add(r);
  return state_from_journal(summary);
}

Campaign::Campaign(std::string id, std::filesystem::path run_dir, sequences::Sequence sequence,
                   Plan plan, instruments::BenchConfig bench, BenchIo& io, EventBus& events,
                   CampaignOptions options, bool resume)
    : id_(std::move(id)),
      dir_(std::move(run_dir)),
      sequence_(std::move(sequence)),
      plan_(std::move(plan)),
      bench_(std::move(bench)),
      io_(io),
      events_(events),
      options_(std::move(options)),
      resume_(resume) {
  snapshot_.id = id_;
  snapshot_.total = plan_.positions.size();
  snapshot_.calibration = nullptr;
  run_start_unix_s_ = unix_now_s();
  std::string expected_csv(records::readings_csv_header());
  if (resume_) {
    // One pass over the journal: what was done, and readings.csv as it must be.
    JournalDerived derived = derive_from_journal(dir_ / "journal.jsonl");
    journaled_ = std::move(derived.summary);
    calibration_rows_->reserve(std::max(plan_.positions.size(), derived.calibration_rows.size()));
    for (const calibration::Reading& row : derived.calibration_rows)
      calibration_rows_->emplace_back(row);
    derived.calibration_rows = {};
    expected_csv = std::move(derived.readings_csv);
    // Kept as text, like the sweeps' to come; the tree is let go.
    if (!journaled_.calibration.is_null())
      snapshot_.calibration = std::make_shared<const std::string>(
          journaled_.calibration.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
    journaled_.calibration = nullptr;
    if (journaled_.start) run_start_unix_s_ = journaled_.start->time_unix_s;
    snapshot_.done = journaled_.measured_count;
  }
  calibration_rows_->reserve(std::max(plan_.positions.size(), calibration_rows_->size()));
  journal_ = std::make_unique<records::JournalWriter>(dir_ / "journal.jsonl");
  // A crash between a reading's record and its row leaves readings.csv behind the journal:
  // it is made to agree with the journal before anything else happens.
  derived_ = std::make_unique<DerivedWorker>(
      std::make_unique<ReadingsCsv>(dir_ / "readings.csv", expected_csv),
      calibration_options_for(bench_, sequence_.meter));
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

void Campaign::pause() {
  std::lock_guard lock(mutex_);
  if (!finished_) pause_requested_ = true;
}

bool Campaign::resume() {
  std::lock_guard lock(mutex_);
  if (!pause_requested_) return false;
  pause_requested_ = false;
  wake_.notify_all();
  return true;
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
  std::lock_guard lock(mutex_);
  if (!ack_pending_) return false;
  acked_ = true;
  wake_.notify_all();
  return true;
}

void Campaign::shut_down() {
  std::lock_guard lock(mutex_);
  shutdown_requested_ = true;
  wake_.notify_all();
}

json RunSnapshot::calibration_json() const {
  return calibration ? json::parse(*calibration, nullptr, false) : json();
}

RunSnapshot Campaign::snapshot() const {
  std::lock_guard lock(mutex_);
  return snapshot_;
}

RunProgress Campaign::progress() const {
  std::lock_guard lock(mutex_);
  return static_cast<const RunProgress&>(snapshot_);
}

bool Campaign::finished() const {
  std::lock_guard lock(mutex_);
  return finished_;
}

void Campaign::flush_deferred() {
  while (!deferred_.empty()) {
    std::vector<std::function<void()>> work = std::exchange(deferred_, {});
    for (auto& w : work) w();
  }
}

void Campaign::set_state(RunState state) {
  flush_deferred();
  records::StateEvent event{id_, std::string(name_of(state)), std::nullopt, std::nullopt};
  {
    std::lock_guard lock(mutex_);
    if (snapshot_.state == state) return;
    snapshot_.state = state;
    // The step it happens in (index in "steps"): the CLI's progress line shows it.
    event.step = snapshot_.current_step;
  }
  events_.publish(std::move(event));
}

void Campaign::journal(records::Body body) {
  flush_deferred();  // what came before this record, first
  records::Record record = append_to_journal(std::move(body));
  journaled_.add(record);
}

records::Record Campaign::append_to_journal(records::Body body, std::string_view calibration_text) {
  if (journal_broken_) throw JournalBroken{"the journal could not be written before"};
  records::Record record{std::move(body), now_iso()};
  try {
    if (const auto* sweep = record.get<records::SweepComplete>();
        sweep && sweep->calibration.is_null())
      journal_->append_sweep_complete(*sweep, calibration_text, record.time);
    else
      journal_->append(record);
  } catch (const std::exception& e) {
    // The journal cut the partial line: it still ends with its last complete record.
    journal_broken_ = true;
    throw JournalBroken{e.what()};
  }
  return record;
}

// The line is written from the calibration's text, which is neither parsed nor copied.
void Campaign::journal_sweep_complete(const records::SweepComplete& sweep,
                                      const std::shared_ptr<const std::string>& calibration_text) {
  journaled_.add(append_to_journal(
      records::SweepComplete{sweep.step, sweep.first_position, sweep.last_position, nullptr,
                             sweep.not_computed},
      calibration_text ? std::string_view(*calibration_text) : std::string_view()));
}

void Campaign::beat() {
  if (options_.heartbeat) options_.heartbeat();
}

template <class Done>
void Campaign::wait_beating(std::unique_lock<std::mutex>& lock,
                            std::optional<std::chrono::steady_clock::time_point> until, Done done) {
  if (!options_.heartbeat) {
    if (until)
      wake_.wait_until(lock, *until, done);
    else
      wake_.wait(lock, done);
    return;
  }
  const auto interval = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(std::clamp(options_.heartbeat_interval_s, 0.001, 3600.0)));
  for (;;) {
    const auto now = std::chrono::steady_clock::now();
    if (until && now >= *until) return;
    const auto slice = until ? std::min(*until, now + interval) : now + interval;
    if (wake_.wait_until(lock, slice, done)) return;
    lock.unlock();
    beat();
    lock.lock();
  }
}

void Campaign::check_stop() {
  std::lock_guard lock(mutex_);
  if (abort_requested_) throw Stop{RunState::aborted};
}

// Settling: a condition variable, so abort and shutdown end it at once (the position it was
// for is not measured yet, so a shutdown leaves the run resumable there).
void Campaign::interruptible_wait(double seconds) {
  if (!(seconds > 0)) return check_stop();  // NaN too
  std::unique_lock lock(mutex_);
  const auto stop = [&] { return abort_requested_ || shutdown_requested_; };
  if (seconds >= forever_s) {
    wait_beating(lock, std::nullopt, stop);
  } else {
    const auto until = std::chrono::steady_clock::now() +
                       std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                           std::chrono::duration<double>(seconds));
    wait_beating(lock, until, stop);
  }
  if (abort_requested_) throw Stop{RunState::aborted};
  if (shutdown_requested_) throw Stop{RunState::interrupted};
}

void Campaign::start_budget() {
  const double budget = std::min(options_.retry_budget_s, forever_s);
  budget_deadline_ = std::chrono::steady_clock::now() +
                     std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                         std::chrono::duration<double>(std::max(budget, 0.0)));
}

bool Campaign::backoff_wait(double seconds) {
  seconds = std::clamp(seconds, 0.0, forever_s);
  const auto until = std::chrono::steady_clock::now() +
                     std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                         std::chrono::duration<double>(seconds));
  if (until > budget_deadline_) return false;
  std::unique_lock lock(mutex_);
  wait_beating(lock, until, [&] { return abort_requested_ || shutdown_requested_; });
  if (abort_requested_) throw Stop{RunState::aborted};
  if (shutdown_requested_) throw Stop{RunState::interrupted};
  return true;
}

void Campaign::journal_fault(const BenchFault& f, const char* phase, const PlannedPosition* p,
                             int attempt, double retry_in_s) {
  // Meter faults are `fault` records (replay serves them back), stage faults `stage_fault`.
  const bool stage = bench_.find_stage(f.instrument()) != nullptr;
  // A meter fault needs a position for replay: the one being worked on, else the next one.
  const PlannedPosition* where = p;
  if (!where)
    for (const PlannedPosition& q : plan_.positions)
      if (!is_measured(q.index)) {
        where = &q;
        break;
      }
  records::InstrumentFault fault;
  if (where) {
    fault.step = where->step;
    fault.position = where->index;
  } else if (!stage) {
    fault.step = 0;
    fault.position = 0;
  }
  fault.phase = phase;
  fault.instrument = f.instrument();
  fault.command = f.command();
  fault.error = f.what();
  fault.attempt = attempt;
  fault.retryable = f.retryable();
  fault.retry_in_s = retry_in_s;
  if (stage)
    journal(records::StageFault{fault});
  else
    journal(records::Fault{fault});
  // Journaled first; then on the bus, for the lifecycle log (warnings) and the dashboard.
  events_.publish(records::FaultEvent{id_, stage, std::move(fault)});
}

double Campaign::tolerance_deg(const std::string& stage) const {
  const instruments::StageConfig* config = bench_.find_stage(stage);
  return sequence_.motion.tolerance_deg.value_or(config ? config->tolerance_deg : 0.05);
}

void Campaign::apply_motion(const std::string& stage) {
  io_.set_motion(stage, sequence_.motion.speed_deg_per_s, sequence_.motion.acceleration_deg_per_s2);
}

// Reconnects (a meter: device clear and its configuration again; a stage: the link, the
// sequence's motion, and homing again when the drive lost its home).
void Campaign::recover_instrument(const std::string& instrument, const PlannedPosition* p) {
  io_.recover(instrument);
  if (!bench_.find_stage(instrument)) return;
  commanded_deg_.erase(instrument);
  measured_deg_.erase(instrument);
  apply_motion(instrument);
  if (!io_.homed(instrument)) {
    journal(records::Rehome{instrument, p ? std::optional(p->step) : std::nullopt,
                            p ? std::optional(p->index) : std::nullopt,
                            "the drive is not homed after reconnecting"});
    set_state(RunState::homing);
    io_.home(instrument);
    measured_deg_[instrument] = 0.0;
  }
}

template <class F>
auto Campaign::with_retry(const char* phase, const PlannedPosition* p, F&& call)
    -> decltype(call()) {
  std::optional<BenchFault> first;
  // Failed attempts per instrument: when the whole bench drops out, each meter of a
  // measurement fails in turn, and each is given its own attempts.
  std::map<std::string, int> attempts;
  int total = 0;
  double backoff_s = options_.backoff_initial_s;
  const auto t0 = std::chrono::steady_clock::now();
  const auto give_up = [&](const BenchFault& last, const std::string& why) -> BenchFault {
    const double spent =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
    std::string message = first->what();
    if (total > 1 || !why.empty()) {
      message += " (" + (why.empty() ? "" : why + "; ") + std::to_string(total) + " attempt" +
                 (total == 1 ? "" : "s") + " in " + seconds_text(spent);
      if (std::string(last.what()) != first->what() || last.instrument() != first->instrument())
        message += "; last: " + last.instrument() + " (" + last.command() + "): " + last.what();
      message += ")";
    }
    return BenchFault(message, first->instrument(), first->command(), false);
  };
  // A refused connection is the instrument (or its server) not being there yet: it costs
  // time within the budget, not an attempt.
  const auto refused = [](const BenchFault& f) {
    const std::string what = f.what();
    return f.command() == "connect" || what.find("refused") != std::string::npos;
  };
  for (;;) {
    try {
      return call();
    } catch (const BenchFault& f) {
      const int attempt = ++attempts[f.instrument()];
      ++total;
      if (!first) first = f;
      const bool again = f.retryable() && attempt < options_.max_attempts;
      journal_fault(f, phase, p, attempt, again ? backoff_s : 0.0);
      if (!again) throw give_up(f, "");
      for (;;) {
        if (!backoff_wait(backoff_s))
          throw give_up(f, "retry budget of " + seconds_text(options_.retry_budget_s) + " spent");
        backoff_s = std::min(backoff_s * 2, options_.backoff_max_s);
        check_stop();
        try {
          recover_instrument(f.instrument(), p);
          break;
        } catch (const BenchFault& r) {
          int& n = attempts[r.instrument()];
          if (!refused(r)) {
            ++n;
            ++total;
          }
          const bool retry = r.retryable() && n < options_.max_attempts;
          journal_fault(r, "recover", p, std::max(n, 1), retry ? backoff_s : 0.0);
          if (!retry) throw give_up(r, "");
        }
      }
    }
  }
}

void Campaign::wait_while_paused() {
  std::unique_lock lock(mutex_);
  if (!pause_requested_ || abort_requested_ || shutdown_requested_) return;
  const RunState before = snapshot_.state;
  lock.unlock();
  io_.prepare_moves({});  // the drives are checked again after the pause
  journal(records::Pause{});
  set_state(RunState::paused);
  lock.lock();
  wait_beating(lock, std::nullopt,
               [&] { return !pause_requested_ || abort_requested_ || shutdown_requested_; });
  lock.unlock();
  journal(records::Resume{});
  set_state(before);
}

void Campaign::home_stage(const std::string& stage, const PlannedPosition* p) {
  commanded_deg_.erase(stage);
  // Starting or resuming the run is the operator's acknowledgement of an alarm the drive
  // latched (a stall that failed the run): reset it, journaled; one that stays fails the run.
  const std::optional<std::string> alarm =
      with_retry("reset alarm", p, [&] { return io_.reset_alarm(stage); });
  if (alarm) journal(records::AlarmReset{stage, *alarm});
  with_retry("home", p, [&] { io_.home(stage); });
  // Where the drive's zero is; the first move measures it (the target 0 is not "reached" yet).
  measured_deg_[stage] = 0.0;
}

StageTargets Campaign::moves_needed(const StageTargets& targets) const {
  StageTargets todo;
  for (const PlannedTarget& target : targets) {
    const std::string& stage = stage_name(bench_, target.stage);
    const double deg = target.deg;
    // Skip a move only to the very target the stage was last commanded to and reached: a
    // tolerance is for judging arrival, never for deciding that a different angle will do.
    const auto last = commanded_deg_.find(stage);
    const auto known = measured_deg_.find(stage);
    if (last != commanded_deg_.end() && std::fabs(last->second - deg) <= 1e-9 &&
        known != measured_deg_.end() && std::fabs(known->second - deg) <= tolerance_deg(stage))
      continue;
    todo.push_back(target);
  }
  return todo;
}

// The next move's first leg, as move_stages() will plan it from where the stages now are:
// checked and written into the drives ahead of it (while the meters integrate at a position,
// while the stages settle after a move), so that after the reading's journal record only the
// command is left to send.
std::vector<StageTarget> Campaign::next_first_leg() const {
  const PlannedAction* a = next_action_;
  std::vector<StageTarget> first;
  if (a && (a->kind == PlannedAction::Kind::measure || a->kind == PlannedAction::Kind::move ||
            a->kind == PlannedAction::Kind::park)) {
    const StageTargets todo = moves_needed(plan_.targets_of(*a));
    if (!todo.empty()) {
      const auto legs = approach_legs(bench_, todo, measured_deg_);
      if (!legs.empty())
        for (const PlannedTarget& t : legs.front())
          first.push_back({stage_name(bench_, t.stage), t.deg});
    }
  }
  return first;
}

void Campaign::move_stages(const StageTargets& targets, const PlannedPosition* p) {
  const StageTargets todo = moves_needed(targets);
  double settle_s = 0;
  for (const PlannedTarget& t : todo)
    settle_s =
        std::max(settle_s, sequence_.motion.settle_s.value_or(bench_.stages[t.stage].settle_s));
  if (todo.empty()) return;
  check_stop();
  // "moving" once the drives are commanded, after the previous position's events.
  defer([this] { set_state(RunState::moving); });
  for (const PlannedTarget& t : todo) commanded_deg_.erase(stage_name(bench_, t.stage));
  // The stages move together, each reaching its target from the plan's side (approach_legs);
  // after a recovery the legs are planned again from where the stages then are.
  std::set<StageIndex> arrived;
  with_retry("move", p, [&] {
    StageTargets left;
    for (const PlannedTarget& target : todo)
      if (!arrived.count(target.stage)) left.push_back(target);
    for (const StageTargets& leg : approach_legs(bench_, left, measured_deg_)) {
      std::vector<StageTarget> go;
      for (const PlannedTarget& t : leg) go.push_back({stage_name(bench_, t.stage), t.deg});
      const std::vector<double> at = io_.move_together_then(go, [this] { flush_deferred(); });
      for (std::size_t i = 0; i < go.size(); ++i) {
        const double tolerance = tolerance_deg(go[i].stage);
        measured_deg_[go[i].stage] = at.at(i);
        if (!(std::fabs(at[i] - go[i].target_deg) <= tolerance))
          throw BenchFault(go[i].stage + ": stopped at " + degrees_text(at[i]) + ", not within " +
                               degrees_text(tolerance) + " of the commanded " +
                               degrees_text(go[i].target_deg),
                           go[i].stage, "move to " + degrees_text(go[i].target_deg), true);
        for (const PlannedTarget& t : left)
          if (t.stage == leg[i].stage && t.deg == go[i].target_deg) arrived.insert(t.stage);
      }
    }
  });
  const auto arrived_at = std::chrono::steady_clock::now();
  set_state(RunState::moving);  // a recovery may have homed in between
  for (const PlannedTarget& t : todo) commanded_deg_[stage_name(bench_, t.stage)] = t.deg;
  set_state(RunState::settling);
  // After a plain move the next one is prepared now, within the settle (which counts from the
  // arrival); after a position's, while its meters integrate (measure_preparing).
  if (!p) io_.prepare_moves(next_first_leg());
  interruptible_wait(
      settle_s * bench_.time_scale.value_or(1.0) -
      std::chrono::duration<double>(std::chrono::steady_clock::now() - arrived_at).count());
}

void Campaign::measure_position(const PlannedPosition& p) {
  beat();
  take_calibrations(derived_->take_finished());
  move_stages(p.stage_deg, &p);
  set_state(RunState::measuring);
  // Equal samples are no evidence of a lost INIT (a noise-free channel that does not change
  // within a sweep reads the same every time): the driver detects a lost trigger by protocol.
  with_retry("configure", &p, [&] { io_.configure_meters(sequence_.meter, p.samples); });
  std::vector<ChannelReading> readings = with_retry("measure", &p, [&] {
    std::vector<ChannelReading> r = io_.measure_preparing(p.channels.to_vector(), next_first_leg());
    // Every reading above range once may be a glitch; three times, the range is too small.
    for (const ChannelReading& c : r)
      if (c.samples_v.empty())
        throw BenchFault(
            c.meter +
                ": every reading above range (9.9E37): the range is too small for this output",
            c.meter, "READ?", true);
    return r;
  });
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

  const double sweep = measured_deg_.count(bench_.sweep_stage().name)
                           ? measured_deg_[bench_.sweep_stage().name]
                           : 0.0;
  const instruments::StageConfig* index_stage = bench_.index_stage();
  const double index = index_stage && measured_deg_.count(index_stage->name)
                           ? measured_deg_[index_stage->name]
                           : 0.0;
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
  record.time_s = unix_now_s() - run_start_unix_s_;
  journal(record);  // durable before the engine moves on
  ++measured_this_session_;
  records::ProgressEvent progress{id_, 0, 0, p.step, std::nullopt};
  {
    // Not snapshot(): that copies the latest calibration, which grows with the run.
    std::lock_guard lock(mutex_);
    snapshot_.done = journaled_.measured_count;
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
    snapshot_.eta_s =
        elapsed / double(measured_this_session_) * double(snapshot_.total - snapshot_.done);
    progress.done = snapshot_.done;
    progress.total = snapshot_.total;
    progress.eta_s = snapshot_.eta_s;
  }
  add_calibration_row(record);
  // The events, and readings.csv (one row each, nothing rebuilt; the row appended and
  // fdatasync'd off the engine's thread, never waited for), once the next move is commanded:
  // what they cost the engine, and the consumers they wake, come while the stages turn, not
  // between this record and the command. readings.csv follows the journal by at most the rows
  // of DerivedWorker::rows_gather_time on a crash, and is rebuilt from it on resume.
  defer([this, event = records::reading_event(id_, record), progress = std::move(progress),
         record = std::move(record), index = p.index]() mutable {
    events_.publish(std::move(event));
    events_.publish(std::move(progress));
    check_derived_files();
    derived_->append_row(std::move(record));
    complete_sweeps_up_to(index);
  });
}

void Campaign::add_calibration_row(const records::Reading& reading) {
  if (calibration_rows_->size() == calibration_rows_->capacity()) {
    // More rows than planned positions (never in a plan's run): a larger store; the sweeps
    // under way keep the old one alive.
    auto larger = std::make_shared<std::vector<calibration::PackedReading>>();
    larger->reserve(std::max<std::size_t>(2 * calibration_rows_->capacity(), 64));
    larger->assign(calibration_rows_->begin(), calibration_rows_->end());
    calibration_rows_ = std::move(larger);
  }
  calibration_rows_->emplace_back(records::calibration_row(reading, calibration_rows_->size() + 2));
}

void Campaign::check_derived_files() {
  if (const auto error = derived_->csv_error())
    throw std::runtime_error("cannot write the run's files: " + *error);
}

void Campaign::take_calibrations(std::vector<SweepCalibration> finished) {
  for (SweepCalibration& sweep : finished) {
    // A calibration grows with the run (its residuals): the engine holds it as one text, made
    // on the calibration thread, that the journal line, calibration.json, the snapshot and the
    // event all come from or share.
    std::shared_ptr<const std::string> calibration = std::move(sweep.calibration);
    journal_sweep_complete(
        records::SweepComplete{sweep.step, sweep.first_position, sweep.last_position, nullptr,
                               calibration ? std::nullopt : std::optional(sweep.not_computed)},
        calibration);
    if (!calibration) {
      events_.publish(records::CalibrationEvent{id_, sweep.step, json(nullptr)});
      continue;
    }
    write_calibration_json(dir_ / "calibration.json", *calibration);
    {
      std::lock_guard lock(mutex_);
      snapshot_.calibration = calibration;  // the previous sweep's goes
    }
    events_.publish_calibration(id_, sweep.step, std::move(calibration));
    last_calibration_of_ = std::pair(sweep.row_count, sweep.measured);
  }
}

// The calibration runs on the derived worker while the engine goes on to the next position;
// it is journaled (sweep_complete) when it comes back.
void Campaign::complete_sweeps_up_to(std::size_t position) {
  for (std::size_t k = 0; k < plan_.sweeps.size(); ++k) {
    const auto [first, last] = plan_.sweeps[k];
    if (last != position) continue;
    SweepCalibration sweep;
    sweep.step = plan_.positions[last].step;
    sweep.first_position = first;
    sweep.last_position = last;
    sweep.rows = calibration_rows_;
    sweep.row_count = calibration_rows_->size();
    sweep.measured = journaled_.measured_count;
    sweep.planned = plan_.positions.size();
    derived_->calibrate(std::move(sweep));
  }
}

void Campaign::execute_action(const PlannedAction& a) {
  {
    std::lock_guard lock(mutex_);
    snapshot_.current_step = a.step;
    snapshot_.current_step_type = std::string(sequences::type_name(sequence_.steps[a.step]));
  }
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
    case PlannedAction::Kind::prompt: {
      const std::string& message = plan_.message_of(a);
      journal(records::Prompt{a.step, message});
      {
        std::lock_guard lock(mutex_);
        snapshot_.prompt = message;
        ack_pending_ = true;
        acked_ = false;
      }
      set_state(RunState::waiting_for_operator);
      events_.publish(records::PromptEvent{id_, a.step, message});
      std::unique_lock lock(mutex_);
      wait_beating(lock, std::nullopt,
                   [&] { return acked_ || abort_requested_ || shutdown_requested_; });
      ack_pending_ = false;
      snapshot_.prompt.clear();
      if (abort_requested_) throw Stop{RunState::aborted};
      if (!acked_) throw Stop{RunState::interrupted};
      lock.unlock();
      journal(records::Ack{a.step});
      break;
    }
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
          (a.kind == PlannedAction::Kind::prompt && journaled_.is_acknowledged(a.step));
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

// The configuration in effect, for the start and resumed records: the report shows the meters'
// settings from there rather than guessing them from run.json.
records::BenchSetup Campaign::bench_setup() const {
  records::BenchSetup b;
  b.name = bench_.name;
  b.mains_frequency_hz = bench_.mains_frequency_hz;
  b.time_scale = bench_.time_scale;
  for (std::size_t k = 0; k < bench_.stages.size(); ++k) {
    const instruments::StageConfig& s = bench_.stages[k];
    const auto& m = sequence_.motion;
    b.stages.push_back({s.name, k == 0 ? "sweep" : "index", s.endpoint, s.counts_per_deg,
                        m.speed_deg_per_s.value_or(s.speed_deg_per_s),
                        m.acceleration_deg_per_s2.value_or(s.acceleration_deg_per_s2),
                        m.tolerance_deg.value_or(s.tolerance_deg),
                        m.settle_s.value_or(s.settle_s)});
  }
  const sequences::MeterSettings& ms = sequence_.meter;
  const char* autozero = ms.autozero == sequences::Autozero::off    ? "off"
                         : ms.autozero == sequences::Autozero::once ? "once"
                                                                    : "on";
  for (const instruments::MeterConfig& m : bench_.meters)
    b.meters.push_back({m.name, m.endpoint, m.channel, m.reference, m.timeout_s, ms.range_v,
                        ms.resolution_v, ms.nplc, ms.nplc / bench_.mains_frequency_hz,
                        ms.samples_per_position, autozero, ms.trigger_delay_s});
  return b;
}

// The run's files and its journal agree after any I/O error: the end record is written last,
// and when even it cannot be written the run is interrupted (resumable), in memory as on disk.
void Campaign::finish(RunState state, std::string error) {
  const auto also = [&](const std::string& what) { error += (error.empty() ? "" : "; ") + what; };
  // The run's calibration: the snapshot's (the last sweep's) or one computed here.
  std::shared_ptr<const std::string> calibration;
  bool computed = false;
  TextSource csv = [](const TextSink&) {};  // the journal could not be read: no readings
  ReportData report;
  try {
    // Every queued row appended and every sweep calibration journaled first.
    try {
      take_calibrations(derived_->drain());
    } catch (const JournalBroken&) {
      // Journaled by the end record's attempt below, which says so.
    }
    // readings.csv was appended row by row; only an append that failed leaves it to rebuild.
    // Its text (and the report's copy of it) is streamed from the journal, never held whole.
    JournalDerived derived = derive_from_journal(
        dir_ / "journal.jsonl",
        DeriveOptions{.readings_csv = false, .calibration_rows = false, .calibration = false});
    csv = readings_csv_source(dir_ / "journal.jsonl", derived);
    if (derived_->csv_error())
      write_atomically(dir_ / "readings.csv", [&](std::ostream& out) {
        csv([&](std::string_view piece) { out << piece; });
      });
    report = report_data(std::move(derived));
    // The last sweep's calibration is the run's when nothing was measured after it (the same
    // rows give the same numbers: the Monte Carlo is seeded).
    if (last_calibration_of_ == std::pair(calibration_rows_->size(), journaled_.measured_count)) {
      // Only this thread writes the snapshot's calibration: reading it needs no lock.
      calibration = snapshot_.calibration;
    } else {
      SweepCalibration all;
      all.rows = calibration_rows_;
      all.row_count = calibration_rows_->size();
      all.measured = journaled_.measured_count;
      all.planned = plan_.positions.size();
      calibration = calibrate_sweep(all, calibration_options_for(bench_, sequence_.meter), nullptr);
      computed = calibration != nullptr;
      if (computed) write_calibration_json(dir_ / "calibration.json", *calibration);
    }
    if (derived_->csv_error()) throw std::runtime_error(*derived_->csv_error());
  } catch (const std::exception& e) {
    if (state == RunState::completed) state = RunState::failed;
    also(std::string("cannot write the run's files: ") + e.what());
  }
  json run = read_json_file(dir_ / "run.json");
  const auto write_run_json = [&] {
    run["state"] = name_of(state);
    run["ended"] = now_iso();
    if (!error.empty()) run["error"] = error;
    write_atomically(dir_ / "run.json",
                     run.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
  };
  try {
    write_run_json();
    write_atomically(dir_ / "report.html", [&](std::ostream& out) {
      write_report_html(out, run, csv, calibration.get(), report);
    });
  } catch (const std::exception& e) {
    if (state == RunState::completed) state = RunState::failed;
    also(std::string("cannot write the run's files: ") + e.what());
  }
  try {
    if (is_terminal(state))
      journal(records::End{std::string(name_of(state)), error});
    else
      journal(records::Shutdown{std::string(name_of(state)), error});
  } catch (const JournalBroken& e) {
    if (state != RunState::interrupted) {
      state = RunState::interrupted;
      also("cannot write the journal (" + e.error + "): the run stays resumable");
    }
  }
  try {
    write_run_json();  // the state may have changed above; best effort on a full disk
  } catch (const std::exception&) {
  }
  {
    std::lock_guard lock(mutex_);
    snapshot_.state = state;
    snapshot_.last_error = error.empty() ? snapshot_.last_error : error;
    snapshot_.eta_s = std::nullopt;
    if (computed) snapshot_.calibration = std::move(calibration);
    finished_ = true;
  }
  events_.publish(records::StateEvent{id_, std::string(name_of(state)), std::nullopt, error});
}

void Campaign::run() {
  // The engine's timed waits (a settle, a stage's status read at a motion's expected end) wake
  // at their deadline rather than up to 50 us after it (a thread's default timer slack): at
  // time scale 0.1 a position has two such waits.
  ::prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);
  started_ = std::chrono::steady_clock::now();
  RunState final_state = RunState::completed;
  std::string error;
  try {
    if (resume_) {
      journal(records::Resumed{journaled_.measured_count, plan_.positions.size(), bench_setup()});
    } else {
      run_start_unix_s_ = unix_now_s();
      journal(records::Start{id_, run_start_unix_s_, plan_.positions.size(),
                             options_.software_version, bench_setup()});
    }
    io_.clear_abort();
    set_state(RunState::homing);
    // Opening re-checks every instrument (a resumed failed run too).
    start_budget();
    with_retry("open", nullptr, [&] { io_.open(); });
    for (const auto& stage : bench_.stages) apply_motion(stage.name);
    json run = read_json_file(dir_ / "run.json");
    for (const auto& [name, identity] : io_.identities()) run["instruments"][name] = identity;
    run["state"] = "running";
    write_atomically(dir_ / "run.json",
                     run.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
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
      flush_deferred();  // the last position's events and row
    } catch (const std::exception& e) {
      if (final_state == RunState::completed) final_state = RunState::failed;
      error += (error.empty() ? "" : "; ") + std::string(e.what());
    }
    finish(final_state, error);
  } catch (const std::exception& e) {
    // finish() guards every write; this is the last resort (bad_alloc and the like).
    const std::string why = std::string("cannot end the run: ") + e.what();
    const RunState on_disk = state_from_journal(journaled_);
    {
      std::lock_guard lock(mutex_);
      snapshot_.state = on_disk;
      snapshot_.last_error = why;
      finished_ = true;
    }
    events_.publish(records::StateEvent{id_, std::string(name_of(on_disk)), std::nullopt, why});
  }
  io_.close();
}

}  // namespace calbench::daemon
