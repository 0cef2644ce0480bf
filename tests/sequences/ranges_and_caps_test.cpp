// Every motion and timing value has a physical range, the tolerance is checked against the
// steps, the overrides against the stages' registers, and the plan is capped (positions,
// readings, estimated duration): values that made the engine skip moves, settle for 0 s, time
// out at once, overflow a rounding call or plan a million positions are refused at submit.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "test_support.hpp"

namespace calbench::sequences::test {
namespace {

using ::testing::HasSubstr;
using json = nlohmann::json;

ValidationError only(const json& doc, const instruments::BenchConfig& bench = sim_bench()) {
  const std::vector<ValidationError> errors = validate(doc, bench);
  EXPECT_EQ(errors.size(), 1u) << [&] {
    std::string all;
    for (const ValidationError& e : errors) all += e.to_string() + "\n";
    return all;
  }();
  return errors.empty() ? ValidationError{} : errors.front();
}

json with_motion(const json& motion) {
  json d = valid_sequence();
  d["motion"] = motion;
  return d;
}

TEST(Ranges, ToleranceLargerThanTheStepIsRefused) {
  // 70 and 1e308 made the engine skip 9 and 17 of 18 moves; the schema's ceiling is 5 deg.
  ValidationError e = only(with_motion({{"tolerance_deg", 70}}));
  EXPECT_EQ(e.pointer, "/motion/tolerance_deg");
  EXPECT_EQ(e.reason, "must be <= 5 (got 70)");
  EXPECT_EQ(only(with_motion({{"tolerance_deg", 1e308}})).reason, "must be <= 5 (got 1e+308)");
  EXPECT_EQ(only(with_motion({{"tolerance_deg", 0}})).reason, "must be > 0 (got 0)");

  // Within the schema, but not below half of this sequence's 6 deg step.
  json d = with_motion({{"tolerance_deg", 3}});
  d["steps"][2]["step_deg"] = 6;
  d["steps"][2]["count"] = 60;
  e = only(d);
  EXPECT_EQ(e.pointer, "/motion/tolerance_deg");
  EXPECT_THAT(e.reason, HasSubstr("3 deg is not below half the step of /steps/2 (6 deg)"));
  d["motion"]["tolerance_deg"] = 2.9;
  EXPECT_TRUE(validate(d).empty());
}

TEST(Ranges, StepTooFineForTheBenchsTolerance) {
  // The bench's in-position tolerance is 0.05 deg: a 0.08 deg step cannot be told apart.
  json d = valid_sequence();
  d["steps"][2]["step_deg"] = 0.08;
  d["steps"][2]["count"] = 10;
  const ValidationError e = only(d);
  EXPECT_EQ(e.pointer, "/steps/2/step_deg");
  EXPECT_THAT(e.reason, HasSubstr("not more than twice the in-position tolerance of stage "
                                  "\"sweep\" (0.05 deg)"));
  d["motion"] = {{"tolerance_deg", 0.01}};  // a finer tolerance makes it valid
  EXPECT_TRUE(validate(d).empty());
}

TEST(Ranges, SpeedsAndAccelerations) {
  EXPECT_EQ(only(with_motion({{"speed_deg_per_s", 1e308}})).reason,
            "must be <= 3600 (got 1e+308)");  // used to overflow a rounding call
  EXPECT_EQ(only(with_motion({{"speed_deg_per_s", -3}})).reason, "must be > 0 (got -3)");
  EXPECT_EQ(only(with_motion({{"acceleration_deg_per_s2", 1e9}})).pointer,
            "/motion/acceleration_deg_per_s2");
  // Positive, but below one count per second at 1000 counts/deg: the drive would not move.
  const ValidationError e = only(with_motion({{"speed_deg_per_s", 1e-4}}));
  EXPECT_EQ(e.pointer, "/motion/speed_deg_per_s");
  EXPECT_THAT(e.reason, HasSubstr("0.0001 deg/s is 0 counts for stage \"sweep\""));
  EXPECT_TRUE(
      validate(with_motion({{"speed_deg_per_s", 3}, {"acceleration_deg_per_s2", 6}})).empty());
}

TEST(Ranges, SettleAndTriggerDelay) {
  EXPECT_EQ(only(with_motion({{"settle_s", 1e308}})).reason, "1e+308 is outside 0..3600");
  EXPECT_EQ(only(with_motion({{"settle_s", 3600.5}})).pointer, "/motion/settle_s");
  EXPECT_TRUE(validate(with_motion({{"settle_s", 0}})).empty());
  json d = valid_sequence();
  d["meter"]["trigger_delay_s"] = 1e308;
  EXPECT_EQ(only(d).pointer, "/meter/trigger_delay_s");
  d["meter"]["trigger_delay_s"] = 3600;
  EXPECT_TRUE(validate(d).empty());
}

// A sequence of `sweeps` sweeps of `count` positions, fine steps within the sim bench's room.
json many_positions(int sweeps, int count, double step_deg) {
  json d = valid_sequence();
  json steps = json::array({{{"type", "home"}}});
  for (int i = 0; i < sweeps; ++i)
    steps.push_back({{"type", "sweep"},
                     {"stage", "sweep"},
                     {"axis", "Z"},
                     {"start_deg", 0},
                     {"step_deg", step_deg},
                     {"count", count}});
  d["steps"] = steps;
  return d;
}

TEST(PlanCaps, Positions) {
  EXPECT_TRUE(validate(many_positions(2, 4000, 0.15)).empty());
  const ValidationError e = only(many_positions(3, 4000, 0.15));
  EXPECT_EQ(e.pointer, "/steps");
  EXPECT_EQ(e.reason, "the sequence measures 12000 positions, more than 10000");
  // The plan bomb of the report: 40 sweeps of 100,000 positions in 5 KB.
  const std::vector<ValidationError> bomb = validate(many_positions(40, 100000, 0.001));
  ASSERT_EQ(bomb.size(), 40u);  // one per sweep
  EXPECT_EQ(bomb[0].pointer, "/steps/1/count");
  EXPECT_EQ(bomb[0].reason, "100000 is outside 1..10000");
  EXPECT_EQ(bomb[39].pointer, "/steps/40/count");
}

TEST(PlanCaps, Readings) {
  json d = many_positions(1, 2500, 0.2);
  d["meter"]["samples_per_position"] = 400;  // 1,000,000 readings: the cap
  EXPECT_TRUE(validate(d).empty());
  d["meter"]["samples_per_position"] = 401;
  const ValidationError e = only(d);
  EXPECT_EQ(e.pointer, "/steps");
  EXPECT_EQ(e.reason, "the sequence takes 1002500 readings, more than 1000000");
}

TEST(PlanCaps, EstimatedDuration) {
  // On the real bench (time scale 1): 400 positions of one hour's settle each.
  json d = many_positions(1, 400, 0.5);
  d["motion"] = {{"settle_s", 3600}};
  const ValidationError e = only(d, example_bench());
  EXPECT_EQ(e.pointer, "/steps");
  EXPECT_THAT(e.reason, HasSubstr("the sequence would take at least 16.6"));
  EXPECT_THAT(e.reason, HasSubstr("days, more than 7"));
  d["motion"]["settle_s"] = 1200;  // 5.6 days
  EXPECT_TRUE(validate(d, example_bench()).empty());
  // The shipped sequences are far from every cap.
  for (const char* name : {"paper-3axis.json", "quick-check.json", "noise-dwell.json"})
    EXPECT_NO_THROW((void)load_sequence(source_dir() / "sequences" / name, example_bench()))
        << name;
}

}  // namespace
}  // namespace calbench::sequences::test
