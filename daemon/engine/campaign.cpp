#include "campaign.hpp"

#include <cmath>
#include <fstream>

#include "bench_io.hpp"
#include "event_bus.hpp"
#include "journal.hpp"
#include "run_files.hpp"

namespace calbench::daemon {

namespace {

using nlohmann::json;

// Thrown inside the engine thread to leave the plan at a safe point.
struct Stop {
  RunState state;
};

std::string now_iso() {
  const auto now = std::chrono::system_clock::now();
  const std::time_t t = std::chrono::system_clock::to_time_t(now);
  const auto us =
      std::chrono::duration_cast<std::chrono::microseconds>(now.time_since_epoch()).count() %
      1000000;
  char buffer[64];
  std::strftime(buffer, sizeof buffer, "%Y-%m-%dT%H:%M:%S", std::gmtime(&t));
  char out[80];
  std::snprintf(out, sizeof out, "%s.%06lldZ", buffer, static_cast<long long>(us));
  return out;
}

double unix_now_s() {
  return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count();
}

std::string channel_name(calibration::Axis c) {
  return std::string("u_") + char(std::tolower(calibration::name_of(c)));
}

json read_json_file(const std::filesystem::path& path) {
  std::ifstream in(path);
  if (!in) return json::object();
  try {
    return json::parse(in);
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

RunState state_from_journal(const std::vector<json>& records) {
  for (auto it = records.rbegin(); it != records.rend(); ++it) {
    if (it->value("type", "") != "end") continue;
    const std::string s = it->value("state", "");
    if (s == "completed") return RunState::completed;
    if (s == "aborted") return RunState::aborted;
    if (s == "failed") return RunState::failed;
  }
  return RunState::interrupted;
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
  if (resume_) {
    records_ = read_journal(dir_ / "journal.jsonl").records;
    for (const json& r : records_) {
      const std::string type = r.value("type", "");
      if (type == "reading") measured_.insert(r.at("position").get<std::size_t>());
      if (type == "ack") acknowledged_steps_.insert(r.at("step").get<std::size_t>());
      if (type == "sweep_complete") snapshot_.calibration = r.value("calibration", json());
      if (type == "start") run_start_unix_s_ = r.value("time_unix_s", run_start_unix_s_);
    }
    snapshot_.done = measured_.size();
  }
  journal_ = std::make_unique<Journal>(dir_ / "journal.jsonl");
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

RunSnapshot Campaign::snapshot() const {
  std::lock_guard lock(mutex_);
  return snapshot_;
}

bool Campaign::finished() const {
  std::lock_guard lock(mutex_);
  return finished_;
}

void Campaign::set_state(RunState state) {
  json event{{"run", id_}, {"state", name_of(state)}};
  {
    std::lock_guard lock(mutex_);
    if (snapshot_.state == state) return;
    snapshot_.state = state;
    // The step it happens in (index in "steps"): the CLI's progress line shows it.
    if (snapshot_.current_step) event["step"] = *snapshot_.current_step;
  }
  events_.publish("state", std::move(event));
}

void Campaign::journal(json record) {
  record["time"] = now_iso();
  journal_->append(record);
  records_.push_back(std::move(record));
}

void Campaign::check_stop() {
  std::lock_guard lock(mutex_);
  if (abort_requested_) throw Stop{RunState::aborted};
}

// Settle and operator waits: a condition variable, so abort and shutdown end them at once.
void Campaign::interruptible_wait(double seconds) {
  if (seconds <= 0) return check_stop();
  std::unique_lock lock(mutex_);
  wake_.wait_for(lock, std::chrono::duration<double>(seconds), [&] { return abort_requested_; });
  if (abort_requested_) throw Stop{RunState::aborted};
}

void Campaign::wait_while_paused() {
  std::unique_lock lock(mutex_);
  if (!pause_requested_ || abort_requested_ || shutdown_requested_) return;
  const RunState before = snapshot_.state;
  lock.unlock();
  journal({{"type", "pause"}});
  set_state(RunState::paused);
  lock.lock();
  wake_.wait(lock, [&] { return !pause_requested_ || abort_requested_ || shutdown_requested_; });
  lock.unlock();
  journal({{"type", "resume"}});
  set_state(before);
}

void Campaign::move_stages(const StageTargets& targets) {
  bool moved = false;
  double settle_s = 0;
  for (const auto& [stage, deg] : targets) {
    const auto known = measured_deg_.find(stage);
    const instruments::StageConfig* config = bench_.find_stage(stage);
    const double tolerance =
        sequence_.motion.tolerance_deg.value_or(config ? config->tolerance_deg : 0.05);
    if (known != measured_deg_.end() && std::fabs(known->second - deg) <= tolerance) continue;
    check_stop();
    set_state(RunState::moving);
    for (int attempt = 1;; ++attempt) {
      try {
        measured_deg_[stage] = io_.move(stage, deg);
        break;
      } catch (const BenchFault& f) {
        // A stage fault has no meter reading to anchor it: its own type, which replay ignores.
        journal({{"type", "stage_fault"},
                 {"instrument", f.instrument()},
                 {"command", "move " + std::to_string(deg)},
                 {"error", f.what()},
                 {"attempt", attempt}});
        if (!f.retryable() || attempt >= options_.max_attempts) throw;
      }
    }
    moved = true;
    settle_s =
        std::max(settle_s, sequence_.motion.settle_s.value_or(config ? config->settle_s : 0.0));
  }
  if (moved) {
    set_state(RunState::settling);
    interruptible_wait(settle_s * bench_.time_scale.value_or(1.0));
  }
}

void Campaign::measure_position(const PlannedPosition& p) {
  move_stages(p.stage_deg);
  set_state(RunState::measuring);
  std::vector<ChannelReading> readings;
  for (int attempt = 1;; ++attempt) {
    try {
      io_.configure_meters(sequence_.meter, p.samples);
      readings = io_.measure(p.channels);
      // A 34401A keeps its last readings until the next INIT: if an INIT is lost on the line,
      // FETC? hands back the previous position's samples. Bit-identical noisy samples are that.
      for (const ChannelReading& r : readings) {
        const auto last = last_samples_v_.find(r.meter);
        if (r.samples_v.size() >= 2 && last != last_samples_v_.end() && last->second == r.samples_v)
          throw BenchFault(
              r.meter + ": stale readings, identical to the previous measurement (INIT lost?)",
              r.meter, "FETC?", true);
      }
      for (const ChannelReading& r : readings)
        if (r.samples_v.empty())
          throw BenchFault(
              r.meter +
                  ": every reading above range (9.9E37): the range is too small for this output",
              r.meter, "FETC?", false);
      for (const ChannelReading& r : readings) last_samples_v_[r.meter] = r.samples_v;
      break;
    } catch (const BenchFault& f) {
      journal({{"type", "fault"},
               {"step", p.step},
               {"position", p.index},
               {"instrument", f.instrument()},
               {"command", f.command()},
               {"error", f.what()},
               {"attempt", attempt}});
      if (!f.retryable() || attempt >= options_.max_attempts) throw;
      check_stop();
      try {
        io_.recover(f.instrument());
      } catch (const BenchFault& again) {
        journal({{"type", "fault"},
                 {"step", p.step},
                 {"position", p.index},
                 {"instrument", again.instrument()},
                 {"command", "reconnect"},
                 {"error", again.what()},
                 {"attempt", attempt}});
      }
    }
  }

  const double sweep = measured_deg_.count(bench_.sweep_stage().name)
                           ? measured_deg_[bench_.sweep_stage().name]
                           : 0.0;
  const instruments::StageConfig* index_stage = bench_.index_stage();
  const double index = index_stage && measured_deg_.count(index_stage->name)
                           ? measured_deg_[index_stage->name]
                           : 0.0;
  const calibration::Vector3 f = bench_.specific_force_g(sweep, index);
  json commanded = json::object();
  for (const auto& [stage, deg] : p.stage_deg) commanded[stage] = deg;
  json channels = json::object();
  for (const ChannelReading& r : readings)
    channels[channel_name(r.channel)] = {
        {"meter", r.meter}, {"samples_v", r.samples_v}, {"overloads", r.overloads}};
  json record{
      {"type", "reading"},
      {"step", p.step},
      {"position", p.index},
      {"axis", p.axis ? json(std::string(1, calibration::name_of(*p.axis))) : json(nullptr)},
      {"angle_deg", p.angle_deg ? json(*p.angle_deg) : json(nullptr)},
      {"dwell", p.dwell},
      {"sweep_deg", p.stage_deg.empty() ? 0.0 : p.stage_deg.front().second},
      {"index_deg", p.stage_deg.size() > 1 ? p.stage_deg[1].second : 0.0},
      {"commanded_deg", commanded},
      {"measured_deg", {{"sweep", sweep}, {"index", index}}},
      {"f_g", {f[0], f[1], f[2]}},
      {"channels", channels},
      {"time_s", unix_now_s() - run_start_unix_s_}};
  for (const ChannelReading& r : readings)
    if (r.overloads > 0)
      journal(
          {{"type", "overload"},
           {"step", p.step},
           {"position", p.index},
           {"instrument", r.meter},
           {"readings", r.overloads},
           {"error", std::to_string(r.overloads) + " overload reading(s) (9.9E37): above range"}});
  journal(record);  // durable before the engine moves on
  measured_.insert(p.index);
  ++measured_this_session_;
  rewrite_derived_files();

  json means = json::object();
  for (const ChannelReading& r : readings) {
    double s = 0;
    for (double v : r.samples_v) s += v;
    means[channel_name(r.channel)] =
        r.samples_v.empty() ? json(nullptr) : json(s / double(r.samples_v.size()));
  }
  {
    std::lock_guard lock(mutex_);
    snapshot_.done = measured_.size();
    const double elapsed =
        std::chrono::duration<double>(std::chrono::steady_clock::now() - started_).count();
    snapshot_.eta_s =
        elapsed / double(measured_this_session_) * double(snapshot_.total - snapshot_.done);
  }
  events_.publish("reading", {{"run", id_},
                              {"position", p.index},
                              {"step", p.step},
                              {"axis", record["axis"]},
                              {"angle_deg", record["angle_deg"]},
                              {"means_v", means}});
  const RunSnapshot s = snapshot();
  events_.publish("progress", {{"run", id_},
                               {"done", s.done},
                               {"total", s.total},
                               {"step", p.step},
                               {"eta_s", s.eta_s ? json(*s.eta_s) : json(nullptr)}});
  complete_sweeps_up_to(p.index);
}

void Campaign::complete_sweeps_up_to(std::size_t position) {
  for (std::size_t k = 0; k < plan_.sweeps.size(); ++k) {
    const auto [first, last] = plan_.sweeps[k];
    if (last != position) continue;
    const std::string csv = readings_csv_from_journal(records_);
    std::string why;
    const auto calibration = calibrate_readings_csv(csv, &why);
    journal({{"type", "sweep_complete"},
             {"step", plan_.positions[last].step},
             {"first_position", first},
             {"last_position", last},
             {"calibration", calibration ? *calibration : json(nullptr)},
             {"not_computed", calibration ? json(nullptr) : json(why)}});
    if (calibration) write_atomically(dir_ / "calibration.json", calibration->dump(2) + "\n");
    {
      std::lock_guard lock(mutex_);
      if (calibration) snapshot_.calibration = *calibration;
    }
    events_.publish("calibration", {{"run", id_},
                                    {"step", plan_.positions[last].step},
                                    {"calibration", calibration ? *calibration : json(nullptr)}});
  }
}

void Campaign::rewrite_derived_files() {
  write_atomically(dir_ / "readings.csv", readings_csv_from_journal(records_));
}

void Campaign::execute_action(const PlannedAction& a) {
  {
    std::lock_guard lock(mutex_);
    snapshot_.current_step = a.step;
    snapshot_.current_step_type = std::string(sequences::type_name(sequence_.steps[a.step]));
  }
  switch (a.kind) {
    case PlannedAction::Kind::home:
      set_state(RunState::homing);
      for (const std::string& stage : a.stages) {
        check_stop();
        io_.home(stage);
        measured_deg_[stage] = 0.0;
      }
      break;
    case PlannedAction::Kind::move:
    case PlannedAction::Kind::park:
      move_stages(a.targets);
      break;
    case PlannedAction::Kind::measure:
      measure_position(plan_.positions[*a.position]);
      break;
    case PlannedAction::Kind::prompt: {
      journal({{"type", "prompt"}, {"step", a.step}, {"message", a.message}});
      {
        std::lock_guard lock(mutex_);
        snapshot_.prompt = a.message;
        ack_pending_ = true;
        acked_ = false;
      }
      set_state(RunState::waiting_for_operator);
      events_.publish("prompt", {{"run", id_}, {"step", a.step}, {"message", a.message}});
      std::unique_lock lock(mutex_);
      wake_.wait(lock, [&] { return acked_ || abort_requested_ || shutdown_requested_; });
      ack_pending_ = false;
      snapshot_.prompt.clear();
      if (abort_requested_) throw Stop{RunState::aborted};
      if (!acked_) throw Stop{RunState::interrupted};
      lock.unlock();
      journal({{"type", "ack"}, {"step", a.step}});
      acknowledged_steps_.insert(a.step);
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
          (a.kind == PlannedAction::Kind::measure && measured_.count(*a.position)) ||
          (a.kind == PlannedAction::Kind::prompt && acknowledged_steps_.count(a.step));
      if (done) first = i + 1;
    }
    set_state(RunState::homing);
    for (const auto& stage : bench_.stages) {
      io_.home(stage.name);
      measured_deg_[stage.name] = 0.0;
    }
  }
  for (std::size_t i = first; i < plan_.actions.size(); ++i) {
    const PlannedAction& a = plan_.actions[i];
    if (a.kind == PlannedAction::Kind::measure && measured_.count(*a.position)) continue;
    wait_while_paused();
    {
      std::lock_guard lock(mutex_);
      if (shutdown_requested_) throw Stop{RunState::interrupted};
    }
    check_stop();
    execute_action(a);
  }
}

void Campaign::finish(RunState state, const std::string& error) {
  const std::string csv = readings_csv_from_journal(records_);
  write_atomically(dir_ / "readings.csv", csv);
  std::optional<json> calibration = calibrate_readings_csv(csv);
  if (calibration) write_atomically(dir_ / "calibration.json", calibration->dump(2) + "\n");
  if (is_terminal(state)) {
    json end{{"type", "end"}, {"state", name_of(state)}};
    if (!error.empty()) end["error"] = error;
    journal(end);
  } else {
    journal({{"type", "shutdown"}, {"state", name_of(state)}});
  }
  json run = read_json_file(dir_ / "run.json");
  run["state"] = name_of(state);
  run["ended"] = now_iso();
  if (!error.empty()) run["error"] = error;
  write_atomically(dir_ / "run.json",
                   run.dump(2, ' ', false, nlohmann::json::error_handler_t::replace) + "\n");
  write_atomically(dir_ / "report.html", report_html(run, csv, calibration, records_));
  {
    std::lock_guard lock(mutex_);
    snapshot_.state = state;
    snapshot_.last_error = error.empty() ? snapshot_.last_error : error;
    snapshot_.eta_s = std::nullopt;
    if (calibration) snapshot_.calibration = *calibration;
    finished_ = true;
  }
  events_.publish("state", {{"run", id_}, {"state", name_of(state)}, {"error", error}});
}

void Campaign::run() {
  started_ = std::chrono::steady_clock::now();
  RunState final_state = RunState::completed;
  std::string error;
  try {
    if (resume_) {
      journal({{"type", "resumed"}, {"done", measured_.size()}, {"total", plan_.positions.size()}});
    } else {
      run_start_unix_s_ = unix_now_s();
      journal({{"type", "start"},
               {"run", id_},
               {"time_unix_s", run_start_unix_s_},
               {"total_positions", plan_.positions.size()}});
    }
    io_.clear_abort();
    set_state(RunState::homing);
    io_.open();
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
    error = f.instrument().empty()
                ? f.what()
                : f.instrument() + (f.command().empty() ? "" : " (" + f.command() + ")") + ": " +
                      f.what();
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
      error = std::string("park on shutdown failed: ") + e.what();
    }
  }
  try {
    finish(final_state, error);
  } catch (const std::exception& e) {
    // The journal has the readings; the derived files could not be written. Say so, and end.
    const std::string why = std::string("cannot write the run's files: ") + e.what();
    {
      std::lock_guard lock(mutex_);
      snapshot_.state = RunState::failed;
      snapshot_.last_error = why;
      finished_ = true;
    }
    events_.publish("state", {{"run", id_}, {"state", "failed"}, {"error", why}});
  }
  io_.close();
}

}  // namespace calbench::daemon
