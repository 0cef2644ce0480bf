#include "run_log.hpp"

#include <chrono>
#include <cmath>
#include <cstdio>

namespace calbench::daemon {

using nlohmann::json;

namespace {

std::string text_of(const json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : std::string();
}

std::optional<std::size_t> count_of(const json& j, const char* key) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_number_integer() || it->get<std::int64_t>() < 0) return std::nullopt;
  return it->get<std::size_t>();
}

std::optional<double> number_of(const json& j, const char* key) {
  if (!j.is_object()) return std::nullopt;
  const auto it = j.find(key);
  if (it == j.end() || !it->is_number()) return std::nullopt;
  return it->get<double>();
}

// %.6g keeps the digits a calibration is read with (8.58123 V, 1.58042 V/g).
std::string number_text(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.6g", v);
  return buf;
}

std::string seconds_text(double s) {
  char buf[32];
  if (s < 10)
    std::snprintf(buf, sizeof buf, "%.2g s", s);
  else
    std::snprintf(buf, sizeof buf, "%.0f s", s);
  return buf;
}

// "value V/g" or "value +/- u V/g" (u the standard uncertainty, k = 1, to two digits).
std::string with_uncertainty(const json& section, const char* key, const char* unit) {
  const auto v = number_of(section, key);
  if (!v) return "not determined";
  std::string out = number_text(*v);
  if (section.contains("uncertainty"))
    if (const auto u = number_of(section["uncertainty"], key)) {
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.2g", *u);
      out += std::string(" +/- ") + buf;
    }
  return out + " " + unit;
}

// The constants an operator looks for at a sweep's end: the paper's eq. 3 and 6, the tumble
// fit's scale factor and bias.
std::string headline(const json& calibration, const std::string& axis) {
  if (!calibration.is_object() || !calibration.contains("axes") || !calibration["axes"].is_object())
    return "no calibration";
  const json& axes = calibration["axes"];
  if (axis.empty() || !axes.contains(axis) || !axes[axis].is_object()) {
    std::string names;
    for (auto it = axes.begin(); it != axes.end(); ++it)
      names += (names.empty() ? "" : ",") + it.key();
    return "axes " + (names.empty() ? std::string("none") : names);
  }
  const json& a = axes[axis];
  std::string out;
  if (a.contains("paper") && a["paper"].is_object()) {
    const json& p = a["paper"];
    out += "paper additive " + with_uncertainty(p, "additive_v", "V") + ", multiplicative " +
           with_uncertainty(p, "multiplicative_v_per_g", "V/g");
  }
  if (a.contains("tumble") && a["tumble"].is_object()) {
    const json& t = a["tumble"];
    // The bias as the output at 0 g (K1 K0), comparable with the paper's additive constant.
    const bool volts = number_of(t, "bias_v").has_value();
    out += std::string(out.empty() ? "" : "; ") + "tumble K1 " +
           with_uncertainty(t, "scale_factor_v_per_g", "V/g") + ", bias " +
           (volts ? with_uncertainty(t, "bias_v", "V") : with_uncertainty(t, "bias_g", "g"));
    if (const auto rms = number_of(t, "residual_rms_v")) {
      char buf[32];
      std::snprintf(buf, sizeof buf, "%.2g", *rms);
      out += std::string(", residual rms ") + buf + " V";
    }
  }
  return out.empty() ? "no constants for " + axis : out;
}

// What headline() and the positions used read of a calibration: nothing else is built.
const std::vector<std::vector<std::string_view>> headline_members = {
    {"axes", "partial", "positions_used"},
    {},  // every axis
    {"paper", "tumble"},
    {"additive_v", "multiplicative_v_per_g", "scale_factor_v_per_g", "bias_v", "bias_g",
     "residual_rms_v", "uncertainty"}};

bool is_engine_event(const std::string& type) {
  for (const char* t : {"progress", "reading", "state", "calibration", "prompt", "fault"})
    if (type == t) return true;
  return false;
}

bool is_terminal(const std::string& s) {
  return s == "completed" || s == "aborted" || s == "failed" || s == "interrupted";
}

std::string step_text(const std::optional<std::size_t>& step) {
  return step ? "step " + std::to_string(*step) : std::string("no step yet");
}

}  // namespace

std::vector<LogLine> RunLogFormatter::lines_for(const Event& e) {
  if (is_engine_event(e.type)) return engine_event_lines(e);
  std::vector<LogLine> out;
  // The manager's own events (submitted, started, queue: docs/http-api.md "Events").
  const json d = e.data();
  if (!d.is_object()) return out;
  if (e.type == "queue") {
    queued_ = d.contains("queue") && d["queue"].is_array() ? d["queue"].size() : 0;
    return out;
  }
  const std::string id = text_of(d, "run");
  if (id.empty()) return out;
  RunSeen& run = runs_[id];
  const std::string who = "run " + id;

  if (e.type == "submitted") {
    run.total = count_of(d, "total_positions").value_or(run.total);
    std::string line = who + (d.value("queued", false) ? " queued" : " submitted") + ": " +
                       std::to_string(run.total) + " positions";
    if (const auto place = count_of(d, "queue_position"))
      line += ", number " + std::to_string(*place + 1) + " in the queue";
    for (const char* key : {"name", "operator", "sensor_serial"})
      if (const std::string v = text_of(d, key); !v.empty())
        line += std::string(", ") + key + " " + v;
    out.push_back({LogLevel::info, line});
  } else if (e.type == "started") {
    active_ = id;
    run.total = count_of(d, "total_positions").value_or(run.total);
    run.done = count_of(d, "done").value_or(0);
    run.state.clear();
    const std::string progress =
        std::to_string(run.done) + "/" + std::to_string(run.total) + " positions";
    if (const auto attempt = count_of(d, "auto_resume"))
      // A warning: the daemon died under the run (crash, SIGKILL, systemd's watchdog).
      out.push_back({LogLevel::warning,
                     who + " resuming automatically at " + progress + " (attempt " +
                         std::to_string(*attempt) + " of " +
                         std::to_string(count_of(d, "max_auto_resumes").value_or(*attempt)) +
                         "): calbenchd ended without stopping it"});
    else
      out.push_back(
          {LogLevel::info, d.value("resume", false)
                               ? who + " resuming at " + progress
                               : who + " started: " + std::to_string(run.total) + " positions"});
  }
  return out;
}

template <>
void RunLogFormatter::engine_lines(const std::string& who, RunSeen& run,
                                   const records::StateEvent& e, std::vector<LogLine>& out) {
  if (e.step) run.step = e.step;
  const std::string before = run.state;
  run.state = e.state;
  if (is_terminal(e.state)) {
    std::string line = who + " ended " + e.state + " after " + std::to_string(run.done) + "/" +
                       std::to_string(run.total) + " positions";
    if (e.error && !e.error->empty()) line += ": " + *e.error;
    out.push_back({e.state == "failed"        ? LogLevel::error
                   : e.state == "interrupted" ? LogLevel::warning
                                              : LogLevel::info,
                   line});
  } else if (e.state == "paused") {
    out.push_back({LogLevel::info, who + " paused at " + std::to_string(run.done) + "/" +
                                       std::to_string(run.total) + " positions (" +
                                       step_text(run.step) + ")"});
  } else if (before == "paused") {
    out.push_back({LogLevel::info, who + " resumed (" + step_text(run.step) + ")"});
  } else if (before == "waiting-for-operator") {
    out.push_back({LogLevel::info, who + " acknowledged by the operator (" +
                                       step_text(run.prompt_step ? run.prompt_step : run.step) +
                                       "), going on"});
  }
}

template <>
void RunLogFormatter::engine_lines(const std::string& who, RunSeen& run,
                                   const records::PromptEvent& e, std::vector<LogLine>& out) {
  run.step = e.step;
  run.prompt_step = run.step;
  out.push_back({LogLevel::info,
                 who + " waits for the operator (" + step_text(run.step) + "): " + e.message});
}

template <>
void RunLogFormatter::engine_lines(const std::string& who, RunSeen& run,
                                   const records::ReadingEvent& e, std::vector<LogLine>& out) {
  run.step = e.step;
  const std::string axis = e.axis ? std::string(1, calibration::name_of(*e.axis)) : std::string();
  if (!axis.empty()) run.step_axis[e.step] = axis;
  run.position = axis.empty() ? "dwell" : axis;
  if (e.angle_deg && !axis.empty()) run.position += " " + number_text(*e.angle_deg) + " deg";
  out.push_back({LogLevel::debug, who + " position " + std::to_string(e.position) + " (" +
                                      step_text(run.step) + "): " + run.position});
}

template <>
void RunLogFormatter::engine_lines(const std::string&, RunSeen& run,
                                   const records::ProgressEvent& e, std::vector<LogLine>&) {
  if (e.step) run.step = e.step;
  run.done = e.done;
  run.total = e.total;
  run.eta_s = e.eta_s;
}

template <>
void RunLogFormatter::engine_lines(const std::string& who, RunSeen& run,
                                   const records::CalibrationEvent& e, std::vector<LogLine>& out) {
  // A sweep's calibration comes back while the engine is in a later step: it names its own
  // step and leaves the run's current one as it is.
  std::string axis;
  if (const auto it = run.step_axis.find(e.step); it != run.step_axis.end()) axis = it->second;
  const json& calibration = e.calibration;
  // The positions the sweep's calibration used (it comes back while the engine measures on):
  // a partial calibration says how many, a whole one used them all.
  std::size_t used = run.done;
  if (calibration.is_object())
    used = calibration.value("partial", false)
               ? count_of(calibration, "positions_used").value_or(run.done)
               : run.total;
  std::string line = who + " sweep complete (" + step_text(e.step) +
                     (axis.empty() ? "" : ", axis " + axis) + ", " + std::to_string(used) + "/" +
                     std::to_string(run.total) + " positions): ";
  line += calibration.is_null() ? std::string("not computed") : headline(calibration, axis);
  out.push_back({LogLevel::info, line});
}

// Every failed attempt of an instrument exchange; one with a retry is a warning, the attempt
// after which the engine gives up an error (the run's end follows).
template <>
void RunLogFormatter::engine_lines(const std::string& who, RunSeen& run,
                                   const records::FaultEvent& e, std::vector<LogLine>& out) {
  const records::InstrumentFault& f = e.fault;
  if (f.step) run.step = f.step;
  std::string line = who + " fault: " + (f.instrument.empty() ? "bench" : f.instrument) +
                     (f.command.empty() ? "" : " (" + f.command + ")") + " during " + f.phase +
                     ", attempt " + std::to_string(f.attempt > 0 ? f.attempt : 1) + ": " + f.error;
  if (f.retry_in_s > 0)
    line += "; retrying in " + seconds_text(f.retry_in_s);
  else
    line += "; not retried";
  out.push_back({f.retry_in_s > 0 ? LogLevel::warning : LogLevel::error, line});
}

// The engine's events are records (records/events.hpp): read as their types, never by key.
std::vector<LogLine> RunLogFormatter::engine_event_lines(const Event& e) {
  std::vector<LogLine> out;
  records::EventBody event;
  try {
    event = records::event_from_json(e.type, e.summary(headline_members));
  } catch (const std::exception& error) {  // RecordError, or text that is not JSON
    out.push_back({LogLevel::warning,
                   "a " + e.type + " event of the wrong shape is not logged: " + error.what()});
    return out;
  }
  const std::string id = std::visit([](const auto& typed) { return typed.run; }, event);
  if (id.empty()) return out;
  RunSeen& run = runs_[id];
  std::visit([&](const auto& typed) { engine_lines("run " + id, run, typed, out); }, event);
  if (const auto* state = std::get_if<records::StateEvent>(&event);
      state && is_terminal(state->state)) {
    if (active_ == id) active_.clear();
    runs_.erase(id);  // nothing more comes for it, unless it is resumed (a new "started")
  }
  return out;
}

std::string RunLogFormatter::status() const {
  const std::string queue = queued_ ? ", " + std::to_string(queued_) + " queued" : std::string();
  const auto it = active_.empty() ? runs_.end() : runs_.find(active_);
  if (it == runs_.end()) return "idle" + queue;
  const RunSeen& r = it->second;
  std::string out = "run " + active_ + ": " + (r.state.empty() ? "starting" : r.state) + ", " +
                    std::to_string(r.done) + "/" + std::to_string(r.total) + " positions";
  if (r.step) out += ", step " + std::to_string(*r.step);
  if (!r.position.empty()) out += ", " + r.position;
  if (r.eta_s) out += ", ETA " + std::to_string(std::lround(*r.eta_s)) + " s";
  return out + queue;
}

EventSubscriber::EventSubscriber(EventBus& bus, std::function<void(const Event&)> on_event,
                                 std::function<void(std::uint64_t)> on_gap)
    : bus_(bus), on_event_(std::move(on_event)), on_gap_(std::move(on_gap)), last_(bus.last_id()) {
  thread_ = std::jthread([this](std::stop_token stop) { loop(std::move(stop)); });
}

EventSubscriber::~EventSubscriber() { stop(); }

void EventSubscriber::stop() {
  thread_.request_stop();
  if (thread_.joinable()) thread_.join();
}

void EventSubscriber::loop(std::stop_token stop) {
  // The bus wakes it once per batch (EventBatches), so a batch holds what came in meanwhile;
  // stop() wakes it too (the stop token), so that no time-out is needed to see it.
  EventBatches batches(bus_);
  for (;;) {
    const auto batch = batches.wait_after(last_, stop, !stop.stop_requested());
    for (const Event& e : batch) {
      if (e.id > last_ + 1 && on_gap_) on_gap_(e.id - last_ - 1);
      last_ = e.id;
      on_event_(e);
    }
    // Empty only when the bus is closed or stop() was called, and nothing is left to hand over.
    if (batch.empty()) return;
  }
}

}  // namespace calbench::daemon
