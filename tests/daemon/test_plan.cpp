#include <gtest/gtest.h>

#include "calbench/instruments/bench_config.hpp"
#include "calbench/sequences/sequence.hpp"
#include "engine/plan.hpp"

namespace calbench::daemon {
namespace {

const std::string source = CALBENCH_SOURCE_DIR;

struct Loaded {
  instruments::BenchConfig bench =
      instruments::load_bench_config(source + "/config/sim-bench.json");
  sequences::Sequence paper =
      sequences::load_sequence(source + "/sequences/paper-3axis.json", bench);
};

TEST(Plan, PaperSequenceHas108PositionsInThreeSweepsWithEachAxisUpAtAngleZero) {
  const Loaded l;
  const Plan plan = make_plan(l.paper, l.bench);
  ASSERT_EQ(plan.positions.size(), 108u);
  ASSERT_EQ(plan.sweeps.size(), 3u);
  for (const PlannedPosition& p : plan.positions) {
    ASSERT_TRUE(p.axis && p.angle_deg);
    ASSERT_EQ(p.stage_deg.size(), 2u);
    // The kinematics at the planned stage angles put the axis under test at its tumble angle.
    const auto f = l.bench.specific_force_g(p.stage_deg[0].second, p.stage_deg[1].second);
    EXPECT_NEAR(f[calibration::index_of(*p.axis)], std::cos(*p.angle_deg * M_PI / 180.0), 1e-9)
        << "position " << p.index;
    const auto& limits = l.bench.sweep_stage().soft_limits_deg;
    EXPECT_GE(p.stage_deg[0].second, limits[0]);
    EXPECT_LE(p.stage_deg[0].second, limits[1]);
  }
  EXPECT_EQ(*plan.positions[0].axis, calibration::Axis::x);
  EXPECT_EQ(*plan.positions[36].axis, calibration::Axis::y);
  EXPECT_EQ(*plan.positions[72].axis, calibration::Axis::z);
}

TEST(Plan, SweepOfAnAxisOutOfThePlaneIsRefusedNamingTheStep) {
  const Loaded l;
  // Z with the index stage at 90: still in the plane (index turns about z); X at index 0 is not.
  const std::string text = R"({"schema": "calbench.sequence/1", "name": "x-at-0",
    "steps": [{"type": "home"}, {"type": "sweep", "stage": "sweep", "axis": "X", "start_deg": 0,
               "step_deg": 90, "count": 4}]})";
  const sequences::Sequence s = sequences::parse_sequence(text, "x-at-0.json", l.bench);
  try {
    make_plan(s, l.bench);
    FAIL();
  } catch (const PlanError& e) {
    ASSERT_EQ(e.problems().size(), 1u);
    EXPECT_EQ(e.problems()[0].pointer, "/steps/1/axis");
    EXPECT_NE(e.problems()[0].reason.find("not in the sweep's vertical plane"), std::string::npos);
  }
}

TEST(Plan, SweepZeroFollowsTheIndexStage) {
  const Loaded l;
  EXPECT_FALSE(sweep_zero_deg(l.bench, calibration::Axis::x, 0.0));
  ASSERT_TRUE(sweep_zero_deg(l.bench, calibration::Axis::x, 90.0));
  ASSERT_TRUE(sweep_zero_deg(l.bench, calibration::Axis::z, 0.0));
  EXPECT_NEAR(*sweep_zero_deg(l.bench, calibration::Axis::z, 0.0), 0.0, 1e-9);
}

}  // namespace
}  // namespace calbench::daemon
