#include <gtest/gtest.h>

#include "calbench/simulator/stage_model.hpp"

using namespace calbench::simulator;

namespace {
StageParams params() {
  StageParams p;
  p.counts_per_deg = 1000;
  p.speed_counts_per_s = 10000;          // 10 deg/s
  p.acceleration_counts_per_s2 = 20000;  // 20 deg/s^2
  p.in_position_settle_s = 0.1;
  return p;
}
}  // namespace

TEST(StageModel, MoveWhileNotHomedRaisesAlarmThree) {
  StageModel s(params(), TimeScale{1});
  EXPECT_EQ(s.move_to(0, 5000), StageAlarm::not_homed);
  EXPECT_EQ(s.alarm(0), StageAlarm::not_homed);
  EXPECT_FALSE(s.moving(0.1));
  s.reset_alarm(0.2);
  EXPECT_EQ(s.alarm(0.2), StageAlarm::none);
}

TEST(StageModel, TrapezoidalMotionTimingAndInPositionAfterSettle) {
  StageParams p = params();
  p.homed_at_start = true;
  StageModel s(p, TimeScale{1});
  ASSERT_EQ(s.move_to(0, 20000), StageAlarm::none);  // 20 deg: 0.5 s ramp, 1.5 s cruise, 0.5 s
  EXPECT_TRUE(s.moving(0.01));
  EXPECT_FALSE(s.in_position(0.01));
  EXPECT_EQ(s.position_counts(0.5), 2500);   // 0.5 * a * t^2
  EXPECT_EQ(s.position_counts(1.0), 7500);   // 2500 + v * 0.5
  EXPECT_EQ(s.position_counts(2.5), 20000);  // d / v + v / a
  EXPECT_TRUE(s.moving(2.49));
  EXPECT_FALSE(s.moving(2.51));
  EXPECT_FALSE(s.in_position(2.55));  // settling
  EXPECT_TRUE(s.in_position(2.61));
  EXPECT_DOUBLE_EQ(s.position_deg(3), 20.0);
}

TEST(StageModel, TriangularProfileForShortMoves) {
  StageParams p = params();
  p.homed_at_start = true;
  StageModel s(p, TimeScale{1});
  ASSERT_EQ(s.move_to(0, 2000), StageAlarm::none);  // 2 deg < v^2/a = 5 deg
  const double t = 2 * std::sqrt(2000.0 / 20000.0);
  EXPECT_TRUE(s.moving(t - 0.01));
  EXPECT_FALSE(s.moving(t + 0.01));
  EXPECT_EQ(s.position_counts(t / 2), 1000);
}

TEST(StageModel, TimeScaleSpeedsUpAndZeroIsInstant) {
  StageParams p = params();
  p.homed_at_start = true;
  StageModel fast(p, TimeScale{0.01});
  ASSERT_EQ(fast.move_to(0, 20000), StageAlarm::none);
  EXPECT_TRUE(fast.moving(0.02));
  EXPECT_FALSE(fast.moving(0.026));
  StageModel instant(p, TimeScale{0});
  ASSERT_EQ(instant.move_to(0, -20000), StageAlarm::none);
  EXPECT_FALSE(instant.moving(0));
  EXPECT_TRUE(instant.in_position(0));
  EXPECT_EQ(instant.position_counts(0), -20000);
}

TEST(StageModel, HomeThenSoftLimitsAndBadCommand) {
  StageParams p = params();
  p.start_deg = 12.5;
  StageModel s(p, TimeScale{0});
  EXPECT_EQ(s.position_counts(0), 12500);
  EXPECT_FALSE(s.homed(0));
  ASSERT_EQ(s.home(0), StageAlarm::none);
  EXPECT_TRUE(s.homed(0));
  EXPECT_EQ(s.position_counts(0), 0);
  EXPECT_EQ(s.move_to(0, 371000), StageAlarm::soft_limit);
  EXPECT_EQ(s.position_counts(0), 0);
  EXPECT_EQ(s.move_to(0, 1000), StageAlarm::soft_limit);  // refused while in alarm
  s.reset_alarm(0);
  s.set_speed(0);
  EXPECT_EQ(s.move_to(0, 1000), StageAlarm::bad_command);
}

TEST(StageModel, FreezeAtAPositionStallsThereForever) {
  StageParams p = params();
  p.homed_at_start = true;
  StageModel s(p, TimeScale{1});
  s.arm_freeze(5.0, std::nullopt);
  ASSERT_EQ(s.move_to(0, 20000), StageAlarm::none);
  EXPECT_LT(s.position_counts(0.6), 5000);
  EXPECT_EQ(s.position_counts(10), 5000);
  EXPECT_TRUE(s.moving(10));
  EXPECT_FALSE(s.in_position(100));
  EXPECT_EQ(s.move_to(100, 0), StageAlarm::none);  // taken, nothing happens
  EXPECT_EQ(s.position_counts(200), 5000);
  EXPECT_TRUE(s.moving(200));
  s.stop(300);
  EXPECT_FALSE(s.moving(300));
  EXPECT_TRUE(s.in_position(301));
}

TEST(StageModel, FreezeWithAlarmStopsWithTheAlarmAtTheTime) {
  StageParams p = params();
  p.homed_at_start = true;
  StageModel s(p, TimeScale{1});
  s.arm_freeze(std::nullopt, 1.0, StageAlarm::stall);
  ASSERT_EQ(s.move_to(0, 20000), StageAlarm::none);
  EXPECT_EQ(s.alarm(0.99), StageAlarm::none);
  EXPECT_EQ(s.alarm(1.01), StageAlarm::stall);
  EXPECT_EQ(s.position_counts(5), 7500);
  EXPECT_FALSE(s.moving(5));
  EXPECT_FALSE(s.in_position(5));
}
