#include "calbench/simulator/stage_model.hpp"

#include <algorithm>
#include <cmath>
#include <limits>

namespace calbench::simulator {

StageModel::StageModel(StageParams params, TimeScale time)
    : params_(params),
      time_(time),
      speed_counts_per_s_(std::llround(params.speed_counts_per_s)),
      acceleration_counts_per_s2_(std::llround(params.acceleration_counts_per_s2)),
      target_counts_(std::llround(params.start_deg * params.counts_per_deg)),
      position_counts_(static_cast<double>(target_counts_)),
      homed_(params.homed_at_start) {}

double StageModel::elapsed(double now_s) const {
  return time_.physical_elapsed_s(motion_->start_s, now_s);
}

double StageModel::profile_counts(const Motion& m, double e) const {
  const double d = std::fabs(m.to_counts - m.from_counts);
  if (e <= 0 || d == 0) return m.from_counts;
  if (e >= m.duration_s) return m.to_counts;
  const double a = m.accel;
  const bool trapezoid = d >= m.speed * m.speed / a;
  const double t_acc = trapezoid ? m.speed / a : std::sqrt(d / a);
  double s;
  if (e < t_acc)
    s = 0.5 * a * e * e;
  else if (e < m.duration_s - t_acc)
    s = 0.5 * a * t_acc * t_acc + m.speed * (e - t_acc);
  else
    s = d - 0.5 * a * (m.duration_s - e) * (m.duration_s - e);
  return m.from_counts + (m.to_counts > m.from_counts ? s : -s);
}

std::optional<double> StageModel::freeze_elapsed(double /*now_s*/) const {
  if (!freeze_ || !motion_) return std::nullopt;
  const Motion& m = *motion_;
  std::optional<double> best;
  auto consider = [&](double e) {
    if (e <= m.duration_s && (!best || e < *best)) best = e;
  };
  if (freeze_->at_s) {
    if (*freeze_->at_s <= m.start_s)
      consider(0);
    else if (time_.scale > 0)
      consider((*freeze_->at_s - m.start_s) / time_.scale);
  }
  if (freeze_->at_deg) {
    const double at = *freeze_->at_deg * params_.counts_per_deg;
    const double lo = std::min(m.from_counts, m.to_counts);
    const double hi = std::max(m.from_counts, m.to_counts);
    if (at >= lo && at <= hi) {
      // The profile is monotonic: bisect for the instant it passes `at`.
      double a = 0, b = m.duration_s;
      const bool up = m.to_counts >= m.from_counts;
      for (int i = 0; i < 80; ++i) {
        const double mid = 0.5 * (a + b);
        const double p = profile_counts(m, mid);
        ((up ? p < at : p > at) ? a : b) = mid;
      }
      consider(b);
    }
  }
  return best;
}

void StageModel::settle_state(double now_s) {
  if (!motion_) {
    // An alarm due at a time comes whether or not the stage moves.
    if (freeze_ && freeze_->alarm != StageAlarm::none && freeze_->at_s && now_s >= *freeze_->at_s) {
      alarm_ = freeze_->alarm;
      freeze_.reset();
    }
    return;
  }
  const Motion& m = *motion_;
  const double e = elapsed(now_s);
  const std::optional<double> fe = freeze_elapsed(now_s);
  if (fe && e >= *fe) {
    position_counts_ = profile_counts(m, *fe);
    if (freeze_->alarm == StageAlarm::none)
      frozen_ = true;
    else
      alarm_ = freeze_->alarm;
    freeze_.reset();
    ended_s_ = now_s;
  } else if (e >= m.duration_s) {
    position_counts_ = m.to_counts;
    if (m.homing) homed_ = true;
    ended_s_ = m.start_s + time_.real_s(m.duration_s);
  } else {
    position_counts_ = profile_counts(m, e);  // interrupted: stops where it is
    ended_s_ = now_s;
  }
  motion_.reset();
}

void StageModel::start_motion(double now_s, double to_counts, bool homing) {
  Motion m;
  m.start_s = now_s;
  m.from_counts = position_counts_;
  m.to_counts = to_counts;
  m.speed = static_cast<double>(speed_counts_per_s_);
  m.accel = static_cast<double>(acceleration_counts_per_s2_);
  m.homing = homing;
  const double d = std::fabs(to_counts - position_counts_);
  if (d == 0)
    m.duration_s = 0;
  else if (d >= m.speed * m.speed / m.accel)
    m.duration_s = d / m.speed + m.speed / m.accel;
  else
    m.duration_s = 2 * std::sqrt(d / m.accel);
  motion_ = m;
  ended_s_.reset();
}

StageAlarm StageModel::move_to(double now_s, std::int64_t target_counts) {
  settle_state(now_s);
  if (alarm_ != StageAlarm::none) return alarm_;
  if (frozen_) return StageAlarm::none;  // a stalled drive takes the command and does nothing
  if (!homed_) return alarm_ = StageAlarm::not_homed;
  const double target_deg = static_cast<double>(target_counts) / params_.counts_per_deg;
  if (target_deg < params_.soft_limits_deg[0] || target_deg > params_.soft_limits_deg[1])
    return alarm_ = StageAlarm::soft_limit;
  if (speed_counts_per_s_ <= 0 || acceleration_counts_per_s2_ <= 0)
    return alarm_ = StageAlarm::bad_command;
  target_counts_ = target_counts;
  start_motion(now_s, static_cast<double>(target_counts), false);
  return StageAlarm::none;
}

StageAlarm StageModel::home(double now_s) {
  settle_state(now_s);
  if (alarm_ != StageAlarm::none) return alarm_;
  if (frozen_) return StageAlarm::none;
  if (speed_counts_per_s_ <= 0 || acceleration_counts_per_s2_ <= 0)
    return alarm_ = StageAlarm::bad_command;
  homed_ = false;
  target_counts_ = 0;
  start_motion(now_s, 0, true);
  return StageAlarm::none;
}

void StageModel::stop(double now_s) {
  settle_state(now_s);
  frozen_ = false;
  ended_s_ = now_s;
}

void StageModel::reset_alarm(double now_s) {
  settle_state(now_s);
  alarm_ = StageAlarm::none;
  frozen_ = false;
  ended_s_ = now_s;
}

void StageModel::raise_alarm(double now_s, StageAlarm alarm) {
  settle_state(now_s);
  alarm_ = alarm;
}

void StageModel::arm_freeze(std::optional<double> at_deg, std::optional<double> at_s,
                            StageAlarm alarm) {
  freeze_ = Freeze{at_deg, at_s, alarm};
}

std::int64_t StageModel::position_counts(double now_s) const {
  if (!motion_) return std::llround(position_counts_);
  const double e = elapsed(now_s);
  const std::optional<double> fe = freeze_elapsed(now_s);
  if (fe && e >= *fe) return std::llround(profile_counts(*motion_, *fe));
  return std::llround(profile_counts(*motion_, e));
}

double StageModel::position_deg(double now_s) const {
  return static_cast<double>(position_counts(now_s)) / params_.counts_per_deg;
}

StageAlarm StageModel::alarm(double now_s) const {
  if (alarm_ != StageAlarm::none) return alarm_;
  if (!motion_) {
    if (freeze_ && freeze_->alarm != StageAlarm::none && freeze_->at_s && now_s >= *freeze_->at_s)
      return freeze_->alarm;
    return alarm_;
  }
  const std::optional<double> fe = freeze_elapsed(now_s);
  if (fe && elapsed(now_s) >= *fe) return freeze_->alarm;
  return StageAlarm::none;
}

bool StageModel::moving(double now_s) const {
  if (frozen_) return true;
  if (!motion_) return false;
  const double e = elapsed(now_s);
  const std::optional<double> fe = freeze_elapsed(now_s);
  if (fe && e >= *fe) return freeze_->alarm == StageAlarm::none;
  return e < motion_->duration_s;
}

bool StageModel::in_position(double now_s) const {
  if (frozen_ || moving(now_s) || alarm(now_s) != StageAlarm::none) return false;
  double ended_s;
  if (motion_)
    ended_s = motion_->start_s + time_.real_s(motion_->duration_s);
  else if (ended_s_)
    ended_s = *ended_s_;
  else
    return true;  // at rest since power-up
  return time_.physical_elapsed_s(ended_s, now_s) >= params_.in_position_settle_s;
}

bool StageModel::homed(double now_s) const {
  if (homed_) return true;
  return motion_ && motion_->homing && !frozen_ && !moving(now_s) &&
         alarm(now_s) == StageAlarm::none;
}

}  // namespace calbench::simulator
