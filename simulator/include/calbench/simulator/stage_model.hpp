// A simulated rotary stage, independent of any register layout: trapezoidal motion with a speed
// and an acceleration, homing, soft limits, alarms, an in-position flag after a settle, and the
// stall/alarm faults. Time is real seconds since the simulator started; the TimeScale turns it
// into physical time. State is computed from the time asked for, so nothing needs a tick.
#pragma once

#include <array>
#include <cstdint>
#include <optional>

#include "calbench/simulator/physics.hpp"

namespace calbench::simulator {

enum class StageAlarm : std::uint16_t {
  none = 0,
  soft_limit = 1,
  stall = 2,  // stall / following error
  not_homed = 3,
  bad_command = 4,
};

struct StageParams {
  double counts_per_deg = 1000;
  std::array<double, 2> soft_limits_deg{-370, 370};
  double speed_counts_per_s = 30000;
  double acceleration_counts_per_s2 = 60000;
  double in_position_settle_s = 0.05;  // physical seconds from motion end to in-position
  double start_deg = 0;
  bool homed_at_start = false;
};

class StageModel {
 public:
  StageModel(StageParams params, TimeScale time);

  // Commands; each returns the alarm it raised (none when accepted).
  StageAlarm move_to(double now_s, std::int64_t target_counts);
  StageAlarm home(double now_s);
  void stop(double now_s);
  void reset_alarm(double now_s);
  void raise_alarm(double now_s, StageAlarm alarm);
  void set_speed(std::int64_t counts_per_s) { speed_counts_per_s_ = counts_per_s; }
  void set_acceleration(std::int64_t counts_per_s2) { acceleration_counts_per_s2_ = counts_per_s2; }

  // Faults: the running motion (or the next one) freezes when it reaches `deg`, or at real time
  // `at_s`, whichever comes first; the stage then reads moving and never in position. With
  // `alarm`, the drive instead stops there with that alarm.
  void arm_freeze(std::optional<double> at_deg, std::optional<double> at_s,
                  StageAlarm alarm = StageAlarm::none);
  void disarm_freeze() { freeze_.reset(); }
  bool freeze_armed() const { return freeze_.has_value(); }

  std::int64_t position_counts(double now_s) const;
  double position_deg(double now_s) const;
  bool moving(double now_s) const;
  bool in_position(double now_s) const;
  bool homed(double now_s) const;
  bool ready(double now_s) const { return !moving(now_s) && alarm(now_s) == StageAlarm::none; }
  StageAlarm alarm(double now_s) const;

  std::int64_t target_counts() const { return target_counts_; }
  std::int64_t speed_counts_per_s() const { return speed_counts_per_s_; }
  std::int64_t acceleration_counts_per_s2() const { return acceleration_counts_per_s2_; }
  const StageParams& params() const { return params_; }

 private:
  struct Motion {
    double start_s = 0;  // real time
    double from_counts = 0;
    double to_counts = 0;
    double speed = 1;  // counts/s, physical
    double accel = 1;  // counts/s^2, physical
    bool homing = false;
    double duration_s = 0;  // physical
  };
  struct Freeze {
    std::optional<double> at_deg;
    std::optional<double> at_s;
    StageAlarm alarm = StageAlarm::none;
  };

  double profile_counts(const Motion& m, double elapsed_s) const;
  // Physical elapsed time at which the running motion freezes, if it does.
  std::optional<double> freeze_elapsed(double now_s) const;
  double elapsed(double now_s) const;
  void settle_state(double now_s);  // folds a finished or interrupted motion into the state
  void start_motion(double now_s, double to_counts, bool homing);

  StageParams params_;
  TimeScale time_;
  std::int64_t speed_counts_per_s_;
  std::int64_t acceleration_counts_per_s2_;
  std::int64_t target_counts_ = 0;
  double position_counts_ = 0;  // when no motion runs
  bool homed_ = false;
  StageAlarm alarm_ = StageAlarm::none;
  std::optional<Motion> motion_;
  std::optional<Freeze> freeze_;
  bool frozen_ = false;            // a freeze happened: moving, never in position, until stop/reset
  std::optional<double> ended_s_;  // real time the last motion ended (for the settle)
};

}  // namespace calbench::simulator
