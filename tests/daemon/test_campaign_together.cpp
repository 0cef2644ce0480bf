// Issue 10: at a sweep start the index and sweep stages move at once and settle once; every
// position is reached from its sweep's side, an approach leg first where the stage comes from
// the other side; no 350 deg unwind in the middle of a sweep.
#include <gtest/gtest.h>

#include <cmath>

#include "fake_bench.hpp"

namespace calbench::daemon::testing {
namespace {

using nlohmann::json;

TEST(EngineTogether, TheStagesMoveAtOnceSettleOnceAndReachEveryPositionFromItsSide) {
  EngineRun r("together", "paper-3axis.json");
  const RunSnapshot s = r.run();
  ASSERT_EQ(s.state, RunState::completed) << s.last_error;
  const auto calls = r.io.calls();
  const Plan plan = make_plan(r.sequence, r.bench);
  // The sweep starts: the first move after the previous sweep's last reading moves both.
  std::vector<std::string> groups;  // the stages of each move_together, in order
  for (const Call& c : calls)
    if (c.op == "move_together") groups.push_back(c.instrument);
  ASSERT_FALSE(groups.empty());
  EXPECT_EQ(groups.front(), "[sweep,index]") << "index to 90 deg with the first X position";
  int both = 0;
  for (const std::string& g : groups) both += g == "[sweep,index]";
  // X's start, both legs of Y's (each stage approaches), the first leg of Z's, the park.
  EXPECT_EQ(both, 5);
  // Settling once per position and once for the park: an approach leg does not settle.
  int settles = 0;
  for (const Event& e : r.events.wait_after(0, std::chrono::milliseconds(0)))
    if (e.type == "state" && e.data().value("state", "") == "settling") ++settles;
  EXPECT_EQ(settles, 109);

  // Every reading was taken where the stages were moved to, each reached moving in its side's
  // direction (the sweep's, the index stage's positive one).
  // The sweep stage's moves, in order, with the reading each one ends at.
  std::map<std::string, double> at{{"sweep", 0.0}, {"index", 0.0}};
  std::map<std::string, double> arrived_from;  // the stage's position before its last move
  std::size_t next_reading = 0;
  for (const Call& c : calls) {
    if (c.op == "home") at[c.instrument] = 0.0;
    if (c.op == "move") {
      arrived_from[c.instrument] = at[c.instrument];
      at[c.instrument] = c.target_deg;
    }
    if (c.op == "measure" && c.instrument == "dmm-x") {
      ASSERT_LT(next_reading, plan.positions.size());
      const PlannedPosition& p = plan.positions[next_reading++];
      for (const auto& [stage, side] : p.approach) {
        double target = 0;
        for (const auto& [n, d] : p.stage_deg)
          if (n == stage) target = d;
        EXPECT_DOUBLE_EQ(at[stage], target) << stage << " at position " << p.index;
        EXPECT_GT(side * (at[stage] - arrived_from[stage]), 0.0)
            << stage << " reached position " << p.index << " (" << target << " deg) from "
            << arrived_from[stage] << " deg";
      }
    }
  }
  EXPECT_EQ(next_reading, 108u);
  // Within a sweep (after its first reading) every move of the sweep stage is one 10 deg step:
  // the old plan unwound 350 deg in the middle of the X and Y sweeps.
  double previous = 0;
  std::size_t measured = 0;
  int within = 0;
  for (const Call& c : calls) {
    if (c.op == "measure" && c.instrument == "dmm-x") ++measured;
    if (c.op != "move" || c.instrument != "sweep") continue;
    if (measured % 36 != 0) {
      ++within;
      EXPECT_NEAR(std::fabs(c.target_deg - previous), 10.0, 1e-9) << "after reading " << measured;
    }
    previous = c.target_deg;
  }
  EXPECT_EQ(within, 105);
}

}  // namespace
}  // namespace calbench::daemon::testing
