// A Modbus rotary stage driven through a register-map profile: home, move absolute in degrees
// and wait until in position, stop, reset an alarm, read position and status.
// Waiting for a move reads the status register at an interval derived from the move (that
// periodic read is the Modbus protocol's only way to learn the state), sleeping in between on
// a condition variable, so request_abort() from another thread wakes it at once.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <limits>
#include <memory>
#include <mutex>
#include <string>

#include "calbench/instruments/modbus_link.hpp"
#include "calbench/instruments/register_map.hpp"
#include "calbench/instruments/uri.hpp"
#include "calbench/instruments/wire_log.hpp"

namespace calbench::instruments {

struct StageOptions {
  double speed_deg_per_s = 10.0;
  double acceleration_deg_per_s2 = 20.0;
  double tolerance_deg = 0.01;  // in position when within; a miss beyond it is retried
  int max_move_retries = 2;     // moves again after a miss, then StageTimeoutError
  double min_deg = -std::numeric_limits<double>::infinity();  // soft limits
  double max_deg = std::numeric_limits<double>::infinity();
  double move_margin_s = 2.0;  // move timeout = distance/speed + speed/accel + margin
  double home_timeout_s = 120.0;
  double settle_s = 0.0;  // wait after "in position" before the final position read
  // A simulated stage moves this much faster than its speed registers say (the bench config's
  // time_scale): the status is read, and the move timed out, on that clock (plus the margin).
  double time_scale = 1.0;
  std::chrono::milliseconds min_poll{10};
  std::chrono::milliseconds max_poll{200};
  ModbusLinkOptions link{};  // used when the stage makes its own link
};

struct StageState {
  StageStatus status;
  std::int64_t position_counts = 0;
  double position_deg = 0.0;
  std::int64_t alarm_code = 0;
};

struct MoveResult {
  double target_deg = 0.0;
  double position_deg = 0.0;
  int attempts = 0;
  double elapsed_s = 0.0;
};

class ModbusStage {
 public:
  // link: the shared connection for this uri's link (ModbusLinkPool); null makes a private one.
  ModbusStage(std::string name, ModbusUri uri, RegisterMapProfile profile,
              StageOptions options = {}, std::shared_ptr<ModbusLink> link = {},
              std::shared_ptr<WireLog> log = {});

  void home();
  MoveResult move_to(double target_deg);
  void stop();
  void reset_alarm();  // StageAlarmError when the alarm stays
  double position_deg();
  StageState read_state();

  // Thread safe. A running home()/move_to() stops the stage and throws StageAbortedError;
  // later calls do too until clear_abort().
  void request_abort();
  void clear_abort();

  const std::string& name() const { return name_; }
  const ModbusUri& uri() const { return uri_; }
  const RegisterMapProfile& profile() const { return profile_; }
  const StageOptions& options() const { return options_; }
  void set_motion(double speed_deg_per_s, double acceleration_deg_per_s2);
  std::string describe() const;  // "stage 'sweep' (unit 1 at modbus-tcp://127.0.0.1:1502)"
  const std::shared_ptr<ModbusLink>& link() const { return link_; }
  // Records every write (address and words), command, move result and error; status polls
  // are not logged (ten a second would drown the rest).
  void set_wire_log(std::shared_ptr<WireLog> log) { log_ = std::move(log); }

 private:
  void home_impl();
  MoveResult move_to_impl(double target_deg);
  void reset_alarm_impl();
  void issue(StageAction action);
  void write_words(std::uint16_t address, std::span<const std::uint16_t> words, StageField field);
  void log(WireDirection direction, const std::string& text) const;
  void write_field(StageField field, std::int64_t value);
  std::string context(std::string_view operation, StageField field) const;
  [[noreturn]] void throw_alarm(const StageState& state, const std::string& during) const;
  // Sleeps, waking early on request_abort(); throws StageAbortedError after stopping.
  void wait_or_abort(std::chrono::steady_clock::duration interval, const std::string& during);
  void check_abort(const std::string& during);

  std::string name_;
  ModbusUri uri_;
  RegisterMapProfile profile_;
  StageOptions options_;
  std::shared_ptr<ModbusLink> link_;
  std::shared_ptr<WireLog> log_;
  std::mutex abort_mutex_;
  std::condition_variable abort_cv_;
  bool abort_requested_ = false;
};

}  // namespace calbench::instruments
