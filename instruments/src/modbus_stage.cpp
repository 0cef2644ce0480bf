#include "calbench/instruments/modbus_stage.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>

#include "calbench/instruments/durations.hpp"
#include "calbench/instruments/errors.hpp"
#include "calbench/instruments/on_time_wait.hpp"

namespace calbench::instruments {
namespace {

using Clock = std::chrono::steady_clock;

std::string deg_text(double deg) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%.4f deg", deg);
  return buf;
}

std::string hex(std::uint32_t word) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%04X", word);
  return buf;
}

// "0x0002" or "0x0002-0x000A".
std::string range_text(std::uint32_t address, std::uint32_t count) {
  return count <= 1 ? hex(address) : hex(address) + "-" + hex(address + count - 1);
}

double seconds_since(Clock::time_point start) {
  return std::chrono::duration<double>(Clock::now() - start).count();
}

// Logs an operation and, when it fails, its error, so the wire log shows why a run stopped.
template <typename F>
auto logged(WireLog* log, const std::string& name, const std::string& what, F&& f) {
  if (log) log->record(name, WireDirection::event, what);
  try {
    return f();
  } catch (const std::exception& e) {
    if (log) log->record(name, WireDirection::event, e.what());
    throw;
  }
}

bool moving_of(const StageStatus& s) { return s.moving.value_or(false) || s.busy.value_or(false); }

}  // namespace

ModbusStage::ModbusStage(std::string name, ModbusUri uri, RegisterMapProfile profile,
                         StageOptions options, std::shared_ptr<ModbusLink> link,
                         std::shared_ptr<WireLog> log)
    : name_(std::move(name)),
      uri_(std::move(uri)),
      profile_(std::move(profile)),
      options_(options),
      link_(link ? std::move(link) : std::make_shared<ModbusLink>(uri_, options.link)),
      log_(std::move(log)) {
  profile_.validate();
  if (log_) link_->set_wire_log(log_);
  if (link_->key() != link_key(uri_)) {
    throw std::invalid_argument(describe() + ": the shared link is " + link_->key());
  }
  set_motion(options_.speed_deg_per_s, options_.acceleration_deg_per_s2);
  if (!(options_.min_deg <= options_.max_deg)) {
    throw std::invalid_argument(describe() + ": soft limits min_deg > max_deg");
  }
}

std::int64_t ModbusStage::counts_for(StageField field, double per_deg_value,
                                     const char* what) const {
  if (!(per_deg_value > 0.0) || !std::isfinite(per_deg_value)) {
    throw std::invalid_argument(describe() + ": " + what + " must be a positive number");
  }
  // Checked in floating point before any conversion: llround of 1e308 is undefined.
  const double counts = per_deg_value * profile_.counts_per_deg;
  if (!profile_.has(field)) return std::max<std::int64_t>(1, std::llround(std::min(counts, 1e9)));
  const RegisterField& f = profile_.at(field);
  if (f.unit != FieldUnit::counts || f.scale != 1.0) {
    // The register holds another unit: what must fit, and be non-zero, is its value.
    std::int64_t held = 0;
    try {
      held = profile_.register_value(field, counts);
    } catch (const ProfileError& e) {
      throw std::invalid_argument(describe() + ": " + what + " " + std::to_string(per_deg_value) +
                                  ": " + e.what());
    }
    if (held == 0 && f.type == RegisterType::u16)
      throw std::invalid_argument(describe() + ": " + what + " " + std::to_string(per_deg_value) +
                                  " rounds to 0 " + std::string(name_of(f.unit)) + " in the " +
                                  std::string(name_of(field)) + " register");
    return std::max<std::int64_t>(1, std::llround(counts));
  }
  const double max_counts = f.type == RegisterType::u16 ? 65535.0 : 2147483647.0;
  if (!(counts < max_counts + 0.5)) {
    char buf[160];
    std::snprintf(buf, sizeof buf,
                  "%s %g does not fit the %s register %s (%s: at most %.0f counts = %g)", what,
                  per_deg_value, std::string(name_of(field)).c_str(),
                  range_text(f.address, f.register_count()).c_str(),
                  f.type == RegisterType::u16 ? "u16" : "i32", max_counts,
                  max_counts / profile_.counts_per_deg);
    throw std::invalid_argument(describe() + ": " + buf);
  }
  return std::max<std::int64_t>(1, std::llround(counts));
}

void ModbusStage::set_motion(double speed_deg_per_s, double acceleration_deg_per_s2) {
  (void)counts_for(StageField::speed, speed_deg_per_s, "speed_deg_per_s");
  (void)counts_for(StageField::acceleration, acceleration_deg_per_s2, "acceleration_deg_per_s2");
  if (profile_.has(StageField::deceleration))
    (void)counts_for(StageField::deceleration, acceleration_deg_per_s2, "acceleration_deg_per_s2");
  options_.speed_deg_per_s = speed_deg_per_s;
  options_.acceleration_deg_per_s2 = acceleration_deg_per_s2;
}

void ModbusStage::write_motion() {
  prepared_.reset();
  arrival_state_.reset();
  char buf[96];
  std::snprintf(buf, sizeof buf, "set motion: speed %g deg/s, acceleration %g deg/s^2",
                options_.speed_deg_per_s, options_.acceleration_deg_per_s2);
  logged(log_.get(), name_, buf, [&] {
    write_field(StageField::speed,
                counts_for(StageField::speed, options_.speed_deg_per_s, "speed_deg_per_s"));
    for (const StageField f : {StageField::acceleration, StageField::deceleration}) {
      if (profile_.has(f))
        write_field(f, counts_for(f, options_.acceleration_deg_per_s2, "acceleration_deg_per_s2"));
    }
    return 0;
  });
}

void ModbusStage::set_wire_log(std::shared_ptr<WireLog> log) {
  log_ = std::move(log);
  if (log_ && link_) link_->set_wire_log(log_);
}

std::string ModbusStage::describe() const {
  return "stage '" + name_ + "' (unit " + std::to_string(uri_.unit) + " at " + link_key(uri_) + ")";
}

std::string ModbusStage::context(std::string_view operation, StageField field) const {
  const auto& f = profile_.at(field);
  return "stage '" + name_ + "' (unit " + std::to_string(uri_.unit) +
         "): " + std::string(operation) + " " + std::string(name_of(field)) + " (register " +
         range_text(f.address, f.register_count()) + ")";
}

void ModbusStage::log(WireDirection direction, const std::string& text) const {
  if (log_) log_->record(name_, direction, text);
}

void ModbusStage::rethrow_logged(const std::string& unit, const std::string& command) const {
  try {
    throw;
  } catch (ModbusExceptionError& e) {
    log(WireDirection::received, unit + "exception " + std::to_string(e.code()) + " (" +
                                     modbus_exception_text(e.code()) + ")");
    e.set_command(command);
    throw;
  } catch (InstrumentError& e) {
    log(WireDirection::event, unit + command + ": " + e.what());
    e.set_command(command);
    throw;
  }
}

void ModbusStage::write_words(std::uint16_t address, std::span<const std::uint16_t> words,
                              StageField field) {
  const std::string unit = "unit " + std::to_string(uri_.unit) + " FC16 ";
  const std::string command = "write " + range_text(address, std::uint32_t(words.size())) + " (" +
                              std::string(name_of(field)) + ")";
  std::string text = unit + command + ":";
  for (const auto w : words) text += " " + hex(w);
  log(WireDirection::sent, text);
  try {
    link_->write_registers(
        uri_.unit, address, words,
        "stage '" + name_ + "' (unit " + std::to_string(uri_.unit) + "): " + command);
  } catch (const InstrumentError&) {
    rethrow_logged(unit, command);
  }
  log(WireDirection::received, unit + "ok");
}

std::vector<std::uint16_t> ModbusStage::read_words(std::uint16_t address, std::uint16_t count,
                                                   const std::string& fields) {
  const std::string unit = "unit " + std::to_string(uri_.unit) + " FC03 ";
  const std::string command = "read " + range_text(address, count) + " (" + fields + ")";
  log(WireDirection::sent, unit + command);
  try {
    auto words = link_->read_registers(
        uri_.unit, address, count,
        "stage '" + name_ + "' (unit " + std::to_string(uri_.unit) + "): " + command);
    return words;
  } catch (const InstrumentError&) {
    rethrow_logged(unit, command);
  }
}

void ModbusStage::write_field(StageField field, std::int64_t value) {
  const auto& f = profile_.at(field);
  // Speed and acceleration are counts/s and counts/s^2 here: the register may hold rpm.
  const bool motion = field == StageField::speed || field == StageField::acceleration ||
                      field == StageField::deceleration || field == StageField::target;
  const auto words =
      encode_field(f, motion ? profile_.register_value(field, static_cast<double>(value)) : value);
  write_words(f.address, words, field);
}

void ModbusStage::issue(StageAction action) {
  log(WireDirection::event, "command " + std::string(name_of(action)));
  if (const auto coil = profile_.command_coils.find(action); coil != profile_.command_coils.end()) {
    // A coil acts on its rising edge: set, then cleared for the next command.
    const std::string unit = "unit " + std::to_string(uri_.unit) + " FC05 ";
    const std::string command =
        "coil " + hex(coil->second) + " (" + std::string(name_of(action)) + ")";
    try {
      for (const bool on : {true, false}) {
        log(WireDirection::sent, unit + command + (on ? " ON" : " OFF"));
        link_->write_coil(
            uri_.unit, coil->second, on,
            "stage '" + name_ + "' (unit " + std::to_string(uri_.unit) + "): " + command);
      }
    } catch (const InstrumentError&) {
      rethrow_logged(unit, command);
    }
    return;
  }
  const std::uint16_t word = profile_.command_word(action);
  const std::uint16_t address = profile_.command_address(action);
  const std::uint16_t words[] = {word};
  write_words(address, words, StageField::command);
  // A remote input acts on its edge and must be released, or the next command is ignored.
  if (profile_.command_style == CommandStyle::bit_pulse) {
    const std::uint16_t released[] = {profile_.command_base_word};
    write_words(address, released, StageField::command);
  }
}

StageState ModbusStage::read_state() {
  const auto& pos = profile_.at(StageField::position);
  const auto& status = profile_.at(StageField::status);
  const auto& alarm = profile_.at(StageField::alarm);
  const std::uint32_t first = std::min({pos.address, status.address, alarm.address});
  const std::uint32_t end =
      std::max({pos.address + pos.register_count(), status.address + status.register_count(),
                alarm.address + alarm.register_count()});
  const auto decode = [](const RegisterField& f, const std::vector<std::uint16_t>& words,
                         std::uint32_t base) {
    return decode_field(f, std::span(words).subspan(f.address - base, f.register_count()));
  };
  StageState s;
  std::int64_t status_word = 0;
  std::string raw;
  if (end - first <= 125) {
    // One request for all three: the usual case, and the values belong to one instant.
    const auto words =
        read_words(static_cast<std::uint16_t>(first), static_cast<std::uint16_t>(end - first),
                   "position, status, alarm");
    for (const auto w : words) raw += " " + hex(w);
    s.position_counts =
        std::llround(profile_.counts_value(StageField::position, decode(pos, words, first)));
    status_word = decode(status, words, first);
    s.alarm_code = decode(alarm, words, first);
    raw = range_text(first, end - first) + ":" + raw;
    // What the motion registers hold comes with the same read where they lie within it.
    const auto within = [&](StageField field) -> std::optional<std::int64_t> {
      if (!profile_.has(field)) return std::nullopt;
      const RegisterField& f = profile_.at(field);
      if (f.address < first || f.address + f.register_count() > end) return std::nullopt;
      return std::llround(profile_.counts_value(field, decode(f, words, first)));
    };
    s.speed_counts = within(StageField::speed);
    s.acceleration_counts = within(StageField::acceleration);
    s.deceleration_counts = within(StageField::deceleration);
  } else {
    const auto read = [&](StageField field) {
      const auto& f = profile_.at(field);
      const auto words = read_words(f.address, f.register_count(), std::string(name_of(field)));
      raw += (raw.empty() ? "" : ", ") + range_text(f.address, f.register_count()) + ":";
      for (const auto w : words) raw += " " + hex(w);
      return decode_field(f, words);
    };
    s.position_counts =
        std::llround(profile_.counts_value(StageField::position, read(StageField::position)));
    status_word = read(StageField::status);
    s.alarm_code = read(StageField::alarm);
  }
  s.status = profile_.decode_status(static_cast<std::uint32_t>(status_word));
  s.position_deg = profile_.deg_from_counts(s.position_counts);
  log(WireDirection::received, "unit " + std::to_string(uri_.unit) + " FC03 " + raw +
                                   " = position " + deg_text(s.position_deg) + ", status " +
                                   hex(s.status.raw) + ", alarm " + std::to_string(s.alarm_code));
  return s;
}

std::optional<bool> ModbusStage::homed() {
  if (!profile_.status_bits.homed) return std::nullopt;
  return read_state().status.homed;
}

StageState ModbusStage::reconnect() {
  prepared_.reset();
  arrival_state_.reset();
  log(WireDirection::event, "reconnect " + link_key(uri_));
  link_->close();
  return read_state();
}

double ModbusStage::position_deg() { return read_state().position_deg; }

void ModbusStage::throw_alarm(const StageState& state, const std::string& during) const {
  const auto& f = profile_.at(StageField::alarm);
  throw StageAlarmError(describe() + ": alarm " + profile_.alarm_text(state.alarm_code) +
                            " in register " + hex(f.address) + " (alarm) " + during +
                            "; position " + deg_text(state.position_deg) + ", status " +
                            hex(state.status.raw),
                        f.address, state.alarm_code);
}

void ModbusStage::request_abort() {
  {
    const std::lock_guard lock(abort_mutex_);
    abort_requested_ = true;
  }
  abort_cv_.notify_all();
}

void ModbusStage::clear_abort() {
  const std::lock_guard lock(abort_mutex_);
  abort_requested_ = false;
}

void ModbusStage::check_abort(const std::string& during) {
  bool abort = false;
  {
    const std::lock_guard lock(abort_mutex_);
    abort = abort_requested_;
  }
  if (abort) {
    try {
      issue(StageAction::stop);
    } catch (const InstrumentError&) {
      // Reported below either way; the abort is what the caller asked for.
    }
    throw StageAbortedError(describe() + ": aborted " + during);
  }
}

void ModbusStage::logged_drive_command(const std::string& what,
                                       const std::function<void()>& command) {
  // The drive's state changes: a move prepared or a state read ahead of it no longer holds.
  prepared_.reset();
  arrival_state_.reset();
  logged(log_.get(), name_, what, [&] {
    command();
    return 0;
  });
}

void ModbusStage::stop() {
  logged_drive_command("stop", [&] { issue(StageAction::stop); });
}

void ModbusStage::home() {
  logged_drive_command("home", [&] { home_impl(); });
}

void ModbusStage::reset_alarm() {
  logged_drive_command("reset alarm", [&] { reset_alarm_impl(); });
}

MoveResult ModbusStage::move_to(double target_deg) {
  return logged(log_.get(), name_, "move to " + deg_text(target_deg), [&] {
    const MoveResult r = move_to_impl(target_deg);
    log(WireDirection::event,
        "at " + deg_text(r.position_deg) + " after " + std::to_string(r.attempts) + " attempt(s)");
    return r;
  });
}

void ModbusStage::reset_alarm_impl() {
  issue(StageAction::reset_alarm);
  const StageState s = read_state();
  if (s.alarm_code != 0 || s.status.alarm.value_or(false)) throw_alarm(s, "after the reset");
}

void ModbusStage::home_impl() {
  const std::string during = "while homing";
  check_abort(during);
  StageState s = read_state();
  const auto text = profile_.alarm_texts.find(s.alarm_code);
  if (s.alarm_code != 0 && text != profile_.alarm_texts.end() && text->second == "not homed" &&
      profile_.commands_action(StageAction::reset_alarm)) {
    // Homing is what that alarm asks for (a drive restarted behind a link loss and was sent a
    // move): reset it and home; any other alarm stays for the operator.
    log(WireDirection::event, "alarm " + profile_.alarm_text(s.alarm_code) + ": reset to home");
    reset_alarm_impl();
    s = read_state();
  }
  if (s.alarm_code != 0 || s.status.alarm.value_or(false)) throw_alarm(s, "before homing");
  // Expected: the way back to the zero at the motion settings (a drive that searches for its
  // switch takes longer: the polls after the expected end space out with the overrun).
  const double expected_s =
      (trapezoid_s(s.position_deg, options_.speed_deg_per_s, options_.acceleration_deg_per_s2) +
       options_.in_position_s) *
      options_.time_scale;
  issue(StageAction::home);
  const auto start = Clock::now();
  bool seen_moving = false;
  while (true) {
    s = read_state();  // the first at once: an alarm the command raised is seen now
    if (s.alarm_code != 0 || s.status.alarm.value_or(false)) throw_alarm(s, during);
    const bool moving = moving_of(s.status);
    seen_moving = seen_moving || moving;
    // Without a homed bit (oriental-az), homing is done at position 0, in position.
    const bool ok = profile_.status_bits.homed ? s.status.homed.value_or(false)
                                               : s.status.in_position.value_or(true);
    if (ok && !moving && (seen_moving || std::fabs(s.position_deg) <= options_.tolerance_deg)) {
      return;
    }
    if (seconds_since(start) > options_.home_timeout_s) {
      try {
        issue(StageAction::stop);
      } catch (const InstrumentError&) {
      }
      throw StageTimeoutError(
          describe() + ": home (command register " + hex(profile_.at(StageField::command).address) +
          "): did not finish within " + human_duration(options_.home_timeout_s) + "; position " +
          deg_text(s.position_deg) + ", status register " +
          hex(profile_.at(StageField::status).address) + " reads " + hex(s.status.raw) +
          "; stopped");
    }
    wait_for(next_read_after(start, expected_s), during);
  }
}

Clock::time_point ModbusStage::next_read_after(Clock::time_point start, double expected_s) const {
  const auto now = Clock::now();
  const auto expected = std::chrono::duration_cast<Clock::duration>(
      std::chrono::duration<double>(std::min(expected_s, 1e6)));
  return now + poll_interval(now - start, expected, options_.min_poll, options_.max_poll);
}

void ModbusStage::wait_for(Clock::time_point until, const std::string& during) {
  {
    std::unique_lock lock(abort_mutex_);
    wait_until_on_time(abort_cv_, lock, until, [&] { return abort_requested_; });
  }
  check_abort(during);
}

MoveResult ModbusStage::move_to_impl(double target_deg) {
  MoveProgress progress = start_move_impl(target_deg);
  const std::string during = "during the move to " + deg_text(target_deg);
  while (true) {
    if (const auto r = poll_move_impl(progress)) return *r;
    wait_for(progress.next_read, during);
  }
}

MoveProgress ModbusStage::start_move(double target_deg) {
  const std::string what = "move to " + deg_text(target_deg);
  return logged(log_.get(), name_, what, [&] { return start_move_impl(target_deg); });
}

std::optional<MoveResult> ModbusStage::poll_move(MoveProgress& progress) {
  try {
    const auto r = poll_move_impl(progress);
    if (r)
      log(WireDirection::event, "at " + deg_text(r->position_deg) + " after " +
                                    std::to_string(r->attempts) + " attempt(s)");
    return r;
  } catch (const std::exception& e) {
    log(WireDirection::event, e.what());
    throw;
  }
}

void ModbusStage::prepare_move(double target_deg) {
  prepared_.reset();
  logged(log_.get(), name_, "prepare move to " + deg_text(target_deg), [&] {
    PreparedMove p{checked_move(target_deg, true), false, options_.speed_deg_per_s,
                   options_.acceleration_deg_per_s2};
    // A drive that starts on its block's trigger would start now: its block waits for the move.
    if (profile_.commands_action(StageAction::move)) {
      write_move_registers(p.progress);
      p.written = true;
    }
    prepared_ = std::move(p);
    return 0;
  });
}

bool ModbusStage::move_prepared(double target_deg) const {
  return prepared_ && prepared_->progress.target_deg == target_deg &&
         prepared_->speed_deg_per_s == options_.speed_deg_per_s &&
         prepared_->acceleration_deg_per_s2 == options_.acceleration_deg_per_s2;
}

MoveProgress ModbusStage::start_move_impl(double target_deg) {
  if (move_prepared(target_deg)) {
    // Checked and written ahead of the move: the command alone starts it. A drive that
    // restarted since (behind an intact RTU line) reads not homed at the first status read,
    // right after the command (poll_move_impl), and is stopped.
    PreparedMove p = std::move(*prepared_);
    prepared_.reset();
    arrival_state_.reset();
    check_abort("during the move to " + deg_text(target_deg));
    p.progress.move_start = Clock::now();
    command_attempt(p.progress, p.written);
    return p.progress;
  }
  prepared_.reset();
  arrival_state_.reset();
  MoveProgress m = checked_move(target_deg);
  m.move_start = Clock::now();
  command_attempt(m);
  return m;
}

MoveProgress ModbusStage::checked_move(double target_deg, bool at_arrival) {
  if (!std::isfinite(target_deg)) {
    throw SoftLimitError(describe() + ": move target is not a number");
  }
  if (target_deg < options_.min_deg || target_deg > options_.max_deg) {
    throw SoftLimitError(describe() + ": move to " + deg_text(target_deg) +
                         " rejected: outside the soft limits [" + deg_text(options_.min_deg) +
                         ", " + deg_text(options_.max_deg) + "]");
  }
  const std::string during = "during the move to " + deg_text(target_deg);
  check_abort(during);
  MoveProgress m;
  m.target_deg = target_deg;
  m.target_counts = profile_.counts_from_deg(target_deg);
  // Right after an arrival nothing was sent to the drive since the poll that found it in
  // position (alarm, homed bit and motion registers checked then): that read is the state.
  m.state = at_arrival && arrival_state_ ? *arrival_state_ : read_state();
  arrival_state_.reset();
  const StageState& s = m.state;
  if (s.alarm_code != 0 || s.status.alarm.value_or(false)) {
    throw_alarm(s, "before the move to " + deg_text(target_deg) + " (reset the alarm first)");
  }
  if (profile_.status_bits.homed && !s.status.homed.value_or(false)) {
    throw StageNotHomedError(
        describe() + ": move to " + deg_text(target_deg) + " refused: not homed (bit " +
            std::to_string(*profile_.status_bits.homed) + " of status register " +
            hex(profile_.at(StageField::status).address) + " reads 0, status " + hex(s.status.raw) +
            "): the drive restarted or was never homed; home it first",
        "read " + hex(profile_.at(StageField::status).address) + " (status)");
  }
  return m;
}

void ModbusStage::command_attempt(MoveProgress& m, bool registers_written) {
  ++m.attempt;
  const double distance_deg = std::fabs(m.target_deg - m.state.position_deg);
  // The timeout keeps its margin over the profile's upper bound; the reads follow the
  // profile's own duration and the drive's in-position window.
  const double ramp_s = options_.speed_deg_per_s / options_.acceleration_deg_per_s2;
  m.timeout_s = (distance_deg / options_.speed_deg_per_s + ramp_s + options_.in_position_s) *
                    options_.time_scale +
                options_.move_margin_s;
  m.expected_s =
      (trapezoid_s(distance_deg, options_.speed_deg_per_s, options_.acceleration_deg_per_s2) +
       options_.in_position_s) *
      options_.time_scale;
  m.seen_moving = false;
  m.settling = false;
  if (!registers_written) write_move_registers(m);
  if (profile_.commands_action(StageAction::move)) issue(StageAction::move);
  m.attempt_start = Clock::now();
  m.next_read = m.attempt_start;  // the first status read follows the command at once
}

void ModbusStage::write_move_registers(MoveProgress& m) {
  const auto speed_counts =
      counts_for(StageField::speed, options_.speed_deg_per_s, "speed_deg_per_s");
  const auto accel_counts = counts_for(StageField::acceleration, options_.acceleration_deg_per_s2,
                                       "acceleration_deg_per_s2");
  // The speed and acceleration are written only when the drive does not hold them: the read
  // that came just before (the status before the move, or the poll that found a miss) read
  // them back. A drive that restarted (default speed) or was set by someone else gets them
  // again; one that does not read back what it was written gets them every time.
  const auto holds = [&](const std::optional<std::int64_t>& has, StageField field,
                         std::int64_t want) {
    // Compared as the register holds them (rpm rounds several count rates to one value).
    return !profile_.has(field) ||
           (has && profile_.register_value(field, static_cast<double>(*has)) ==
                       profile_.register_value(field, static_cast<double>(want)));
  };
  const bool motion_held =
      holds(m.state.speed_counts, StageField::speed, speed_counts) &&
      holds(m.state.acceleration_counts, StageField::acceleration, accel_counts) &&
      holds(m.state.deceleration_counts, StageField::deceleration, accel_counts);
  std::vector<RegisterWrite> writes =
      profile_.move_writes(m.target_counts, speed_counts, accel_counts);
  if (motion_held) {
    // Only when it saves a request: a block that holds them (oriental-az's) stays one write.
    auto lean = profile_.move_writes(m.target_counts, speed_counts, accel_counts, false);
    if (lean.size() < writes.size()) writes = std::move(lean);
  }
  for (const auto& w : writes) {
    const auto field = profile_.field_at(w.address).value_or(StageField::target);
    write_words(w.address, w.words, field);
  }
}

std::optional<MoveResult> ModbusStage::poll_move_impl(MoveProgress& m) {
  const std::string during = "during the move to " + deg_text(m.target_deg);
  check_abort(during);
  StageState& s = m.state;
  s = read_state();
  if (profile_.status_bits.homed && !s.status.homed.value_or(false)) {
    // A drive that restarted (power, behind an intact RTU line) since the checks before the
    // command forgot its home, and its target and speed: stopped, and homed again by the
    // engine (retryable) rather than failed on the alarm it may have raised (3, not homed).
    try {
      issue(StageAction::stop);
    } catch (const InstrumentError&) {
    }
    throw StageNotHomedError(
        describe() + ": " + during + ": not homed (bit " +
            std::to_string(*profile_.status_bits.homed) + " of status register " +
            hex(profile_.at(StageField::status).address) + " reads 0, status " + hex(s.status.raw) +
            ", alarm " + profile_.alarm_text(s.alarm_code) + "): the drive restarted; stopped",
        "read " + hex(profile_.at(StageField::status).address) + " (status)");
  }
  if (s.alarm_code != 0 || s.status.alarm.value_or(false)) throw_alarm(s, during);
  if (m.settling) {
    arrival_state_ = s;
    return MoveResult{m.target_deg, s.position_deg, m.attempt, seconds_since(m.move_start)};
  }
  const bool moving = moving_of(s.status);
  m.seen_moving = m.seen_moving || moving;
  const bool stopped = !moving && s.status.in_position.value_or(true);
  const double miss_deg = std::fabs(s.position_deg - m.target_deg);
  const double elapsed_s = seconds_since(m.attempt_start);
  // A drive may still show its last in-position state right after the command: "stopped" is
  // believed once it was seen moving or the motion's expected time has passed.
  const bool started = m.seen_moving || elapsed_s >= m.expected_s;
  if (stopped && started && miss_deg <= options_.tolerance_deg) {
    if (options_.settle_s <= 0) {
      arrival_state_ = s;
      return MoveResult{m.target_deg, s.position_deg, m.attempt, seconds_since(m.move_start)};
    }
    m.settling = true;
    m.next_read = Clock::now() + std::chrono::duration_cast<Clock::duration>(
                                     std::chrono::duration<double>(options_.settle_s));
    return std::nullopt;
  }
  if (stopped && started) {  // stopped off target: a miss
    const int attempts_allowed = 1 + std::max(0, options_.max_move_retries);
    if (m.attempt >= attempts_allowed)
      throw StageTimeoutError(describe() + ": missed " + deg_text(m.target_deg) + " by " +
                              deg_text(miss_deg) + " (tolerance " +
                              deg_text(options_.tolerance_deg) + ") after " +
                              std::to_string(attempts_allowed) + " attempts");
    command_attempt(m);
    return std::nullopt;
  }
  if (elapsed_s > m.timeout_s) {
    try {
      issue(StageAction::stop);
    } catch (const InstrumentError&) {
    }
    throw StageTimeoutError(
        describe() + ": move to " + deg_text(m.target_deg) + " (target register " +
        hex(profile_.at(StageField::target).address) + "): did not reach it within " +
        human_duration(m.timeout_s) + " (attempt " + std::to_string(m.attempt) + "); position " +
        deg_text(s.position_deg) + ", status register " +
        hex(profile_.at(StageField::status).address) + " reads " + hex(s.status.raw) + "; stopped");
  }
  m.next_read = next_read_after(m.attempt_start, m.expected_s);
  return std::nullopt;
}

double trapezoid_s(double distance_deg, double speed_deg_per_s, double acceleration_deg_per_s2) {
  const double d = std::fabs(distance_deg), v = speed_deg_per_s, a = acceleration_deg_per_s2;
  if (!(d > 0) || !(v > 0) || !(a > 0)) return 0.0;
  return d >= v * v / a ? d / v + v / a : 2.0 * std::sqrt(d / a);
}

Clock::duration poll_interval(Clock::duration elapsed, Clock::duration expected,
                              std::chrono::milliseconds min_poll,
                              std::chrono::milliseconds max_poll) {
  const Clock::duration lo = min_poll, hi = std::max<Clock::duration>(max_poll, min_poll);
  if (elapsed < expected) return std::clamp<Clock::duration>(expected - elapsed, lo, hi);
  return std::clamp<Clock::duration>((elapsed - expected) / 8, lo, hi);
}

}  // namespace calbench::instruments
