// Issue 10: each sweep's positions in one direction, no unwind in the middle, every position
// reached from the same side (an approach leg where the direction would change), within the
// soft limits; a move step goes with the next position's move; a park goes the shortest way.
#include <gtest/gtest.h>

#include <cmath>

#include "calbench/instruments/bench_config.hpp"
#include "calbench/sequences/sequence.hpp"
#include "engine/plan.hpp"

namespace calbench::daemon {
namespace {

const std::string source = CALBENCH_SOURCE_DIR;

instruments::BenchConfig sim_bench() {
  return instruments::load_bench_config(source + "/config/sim-bench.json");
}
sequences::Sequence paper(const instruments::BenchConfig& bench) {
  return sequences::load_sequence(source + "/sequences/paper-3axis.json", bench);
}

}  // namespace

// gtest's text of a target in a failed expectation.
void PrintTo(const PlannedTarget& t, std::ostream* os) {
  *os << "{stage " << int(t.stage) << ", " << t.deg << " deg, side " << t.side << "}";
}

namespace {

// The stages of config/sim-bench.json, by their index in its stages.
constexpr StageIndex sweep = 0, index = 1;

int side_of(const StageTargets& targets, StageIndex stage) {
  const auto t = targets.find(stage);
  return t ? t->side : 0;
}

// Every leg the engine moves, stage by stage, as it carries out the plan (approach_legs from
// where the stages stand, a stage skipped when it was last commanded to the same target).
struct Leg {
  std::string stage;
  double from_deg, to_deg;
  std::optional<std::size_t> position;  // the position this leg is for
  bool last;                            // the leg that ends at the target
};
std::vector<Leg> walk(const Plan& plan, const instruments::BenchConfig& bench) {
  std::vector<Leg> legs;
  std::map<std::string, double> at, commanded;
  for (const auto& s : bench.stages) at[s.name] = 0.0;
  const auto move = [&](const StageTargets& targets, std::optional<std::size_t> position) {
    StageTargets todo;
    for (const PlannedTarget& t : targets) {
      const std::string& name = stage_name(bench, t.stage);
      if (!commanded.count(name) || commanded[name] != t.deg) todo.push_back(t);
    }
    const auto planned = approach_legs(bench, todo, at);
    for (std::size_t i = 0; i < planned.size(); ++i)
      for (const PlannedTarget& t : planned[i]) {
        const std::string& name = stage_name(bench, t.stage);
        bool final = false;
        for (const PlannedTarget& u : todo) final = final || (u.stage == t.stage && u.deg == t.deg);
        legs.push_back({name, at[name], t.deg, position, final});
        at[name] = t.deg;
      }
    for (const PlannedTarget& t : todo) commanded[stage_name(bench, t.stage)] = t.deg;
  };
  for (const PlannedAction& a : plan.actions) {
    if (a.kind == PlannedAction::Kind::home)
      for (const PlannedTarget& t : plan.targets_of(a)) {
        at[stage_name(bench, t.stage)] = 0.0;
        commanded.erase(stage_name(bench, t.stage));
      }
    if (a.kind == PlannedAction::Kind::move || a.kind == PlannedAction::Kind::park)
      move(plan.targets_of(a), std::nullopt);
    if (a.kind == PlannedAction::Kind::measure) {
      const PlannedPosition& p = plan.position_of(a);
      move(p.stage_deg, p.index);
    }
  }
  return legs;
}

TEST(PlanMotion, PaperSweepsRunOneWayWithinTheSoftLimitsWithoutAnUnwind) {
  const auto bench = sim_bench();
  const Plan plan = make_plan(paper(bench), bench);
  const auto& limits = bench.sweep_stage().soft_limits_deg;
  ASSERT_EQ(plan.sweeps.size(), 3u);
  for (const auto& [first, last] : plan.sweeps) {
    const int side = side_of(plan.positions[first].stage_deg, sweep);
    ASSERT_NE(side, 0);
    for (std::size_t i = first; i <= last; ++i) {
      const double deg = plan.positions[i].stage_deg[0].deg;
      EXPECT_GE(deg, limits[0]);
      EXPECT_LE(deg, limits[1]);
      EXPECT_EQ(side_of(plan.positions[i].stage_deg, sweep), side) << "position " << i;
      EXPECT_EQ(side_of(plan.positions[i].stage_deg, index), +1) << "position " << i;
      if (i > first) {  // 10 deg further the same way, every step
        EXPECT_NEAR(side * (deg - plan.positions[i - 1].stage_deg[0].deg), 10.0, 1e-9)
            << "position " << i;
      }
    }
    // The 36 positions span 350 deg: no turn back in the middle.
    EXPECT_NEAR(
        std::fabs(plan.positions[last].stage_deg[0].deg - plan.positions[first].stage_deg[0].deg),
        350.0, 1e-9);
  }
}

TEST(PlanMotion, EveryPaperPositionIsReachedFromItsSideAndTheIndexMovesWithTheSweepStart) {
  const auto bench = sim_bench();
  const Plan plan = make_plan(paper(bench), bench);
  // The index moves of the sequence are carried out with the first position of each sweep.
  for (const PlannedAction& a : plan.actions) EXPECT_NE(a.kind, PlannedAction::Kind::move);
  EXPECT_EQ(plan.positions[0].stage_deg[1].deg, 90.0);
  EXPECT_EQ(plan.positions[36].stage_deg[1].deg, 0.0);
  EXPECT_EQ(plan.positions[72].stage_deg[1].deg, 45.0);

  const std::vector<Leg> legs = walk(plan, bench);
  std::map<std::size_t, int> final_legs;
  int approaches = 0;
  for (const Leg& leg : legs) {
    if (!leg.position) continue;
    const PlannedPosition& p = plan.positions[*leg.position];
    const StageIndex stage = *stage_index(bench, leg.stage);
    const int side = side_of(p.stage_deg, stage);
    if (!leg.last) {
      ++approaches;
      // An approach leg ends short of the target on the far side of its side: 1 deg.
      const double target = p.stage_deg.find(stage).value().deg;
      EXPECT_NEAR(side * (target - leg.to_deg), bench.find_stage(leg.stage)->approach_deg, 1e-9);
      continue;
    }
    ++final_legs[*leg.position];
    EXPECT_GT(side * (leg.to_deg - leg.from_deg), 0.0)
        << leg.stage << " reaches position " << *leg.position << " at " << leg.to_deg
        << " moving the wrong way from " << leg.from_deg;
    // Nothing like the old 350 deg unwind: a sweep step, or a sweep start.
    if (leg.stage == "sweep" && p.index != 0 && p.index != 36 && p.index != 72) {
      EXPECT_NEAR(std::fabs(leg.to_deg - leg.from_deg), 10.0, 1e-9) << "position " << p.index;
    }
  }
  EXPECT_EQ(final_legs.size(), 108u) << "every position has its move";
  // On this bench X and Y run downwards from 90 deg, Z upwards from -360 deg: the sweep stage
  // comes from the other side at every sweep start (from home at 0 up to X's 90, from Y's end
  // at -260 up to 90, from -260 down to Z's -360), the index stage once (90 -> 0 for Y).
  EXPECT_EQ(approaches, 4);
}

TEST(PlanMotion, ParkGoesTheShortestWayToAnEquivalentAngle) {
  const auto bench = sim_bench();
  const Plan plan = make_plan(paper(bench), bench);
  const PlannedAction& park = plan.actions.back();
  ASSERT_EQ(park.kind, PlannedAction::Kind::park);
  const double from = plan.positions.back().stage_deg[0].deg;
  const double to = plan.targets_of(park)[0].deg;
  EXPECT_NEAR(std::remainder(to, 360.0), 0.0, 1e-9) << "parked at an equivalent of 0 deg";
  EXPECT_LE(std::fabs(to - from), 180.0) << "from " << from << " to " << to;
  EXPECT_EQ(side_of(plan.targets_of(park), sweep), 0) << "a park needs no approach";
}

TEST(PlanMotion, ASweepWiderThanTheSoftLimitsTurnsBackOnceAndApproachesAgain) {
  auto bench = sim_bench();
  // 355 deg hold the 350 of a sweep, but X's equivalents of its first position (90 deg, and it
  // runs downwards) leave no room: it has to turn back once.
  bench.stages[0].soft_limits_deg = {-100, 255};
  const std::string text = R"({"schema": "calbench.sequence/1", "name": "narrow",
    "steps": [{"type": "home"}, {"type": "move", "stage": "index", "position_deg": 90},
              {"type": "sweep", "stage": "sweep", "axis": "X", "start_deg": 0, "step_deg": 10,
               "count": 36}]})";
  const sequences::Sequence s = sequences::parse_sequence(text, "narrow.json", bench);
  const Plan plan = make_plan(s, bench);
  int turns = 0;
  const int side = side_of(plan.positions[0].stage_deg, sweep);
  for (std::size_t i = 0; i < plan.positions.size(); ++i) {
    const double deg = plan.positions[i].stage_deg[0].deg;
    EXPECT_GE(deg, -100.0);
    EXPECT_LE(deg, 255.0);
    if (i > 0 && side * (deg - plan.positions[i - 1].stage_deg[0].deg) < 0) ++turns;
  }
  EXPECT_EQ(turns, 1);
  for (const Leg& leg : walk(plan, bench))
    if (leg.last && leg.position && leg.stage == "sweep") {
      EXPECT_GT(side * (leg.to_deg - leg.from_deg), 0.0) << "position " << *leg.position;
    }
}

TEST(PlanMotion, ApproachLegsTurnOnlyWhereTheDirectionWouldChange) {
  const auto bench = sim_bench();  // approach_deg 1 (the default)
  // Both stages reached from below (+1).
  const StageTargets up{{sweep, 30, +1}, {index, 45, +1}};
  // From below: straight there, both stages in one leg.
  auto legs = approach_legs(bench, up, {{"sweep", 20}, {"index", 0}});
  ASSERT_EQ(legs.size(), 1u);
  EXPECT_EQ(legs[0], (StageTargets{{sweep, 30}, {index, 45}}));
  // The index from above: to 44 while the sweep goes straight, then up to 45.
  legs = approach_legs(bench, up, {{"sweep", 20}, {"index", 90}});
  ASSERT_EQ(legs.size(), 2u);
  EXPECT_EQ(legs[0], (StageTargets{{sweep, 30}, {index, 44}}));
  EXPECT_EQ(legs[1], (StageTargets{{index, 45}}));
  // Unknown position (after a recovery), and a negative side: from 31 down to 30.
  legs = approach_legs(bench, {{sweep, 30, -1}}, {});
  ASSERT_EQ(legs.size(), 2u);
  EXPECT_EQ(legs[0], (StageTargets{{sweep, 31}}));
  EXPECT_EQ(legs[1], (StageTargets{{sweep, 30}}));
  // Either side (a park), or no approach distance: one leg.
  EXPECT_EQ(approach_legs(bench, {{sweep, 0, 0}}, {{"sweep", 350}}).size(), 1u);
  auto direct = bench;
  direct.stages[0].approach_deg = 0;
  EXPECT_EQ(approach_legs(direct, {{sweep, 30, +1}}, {{"sweep", 40}}).size(), 1u);
  // The approach point stays within the soft limits: at the low limit there is none.
  EXPECT_EQ(approach_legs(bench, {{sweep, -370, +1}}, {{"sweep", 0}}).size(), 1u);
}

TEST(PlanMotion, PhysicalLimitOfThePaperSequenceAddsItsParts) {
  const auto bench = sim_bench();  // time scale 0.01
  const auto sequence = paper(bench);
  const Plan plan = make_plan(sequence, bench);
  const PlanTime t = physical_limit(plan, sequence, bench);
  // 108 positions x 5 samples x (1.5 ms + 2 x 10 / 50 s), at time scale 0.01.
  EXPECT_NEAR(t.integration_s, 108 * 5 * 0.4015 * 0.01, 1e-9);
  // One settle (0.5 s) per position and one for the park: the index moves share a settle.
  EXPECT_NEAR(t.settle_s, 109 * 0.5 * 0.01, 1e-9);
  // A 10 deg step at 30 deg/s and 60 deg/s^2 never reaches the speed: 2 sqrt(10 / 60) s.
  EXPECT_NEAR(motion_time_s(10, 30, 60), 2 * std::sqrt(10.0 / 60.0), 1e-12);
  EXPECT_NEAR(motion_time_s(90, 30, 60), 90.0 / 30 + 30.0 / 60, 1e-12);
  // Each of the 105 steps within a sweep: its move and the drive's 0.05 s in-position window.
  EXPECT_GT(t.motion_s, 105 * (motion_time_s(10, 30, 60) + 0.05) * 0.01);
  EXPECT_NEAR(t.total_s, t.motion_s + t.settle_s + t.integration_s, 1e-12);
}

}  // namespace
}  // namespace calbench::daemon
