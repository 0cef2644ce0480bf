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
      for (const PlannedTarget& t : p.stage_deg) {
        const std::string& stage = stage_name(r.bench, t.stage);
        const int side = t.side;
        const double target = t.deg;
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

// While the meters integrate at a position (BenchIo::measure(channels, then_preload,
// once_started)), and while the stages settle after a plain move, the engine hands the bench the
// next move's first leg (BenchIo::preload_moves), so that after the reading's journal record only
// the command is left: every preloaded move is exactly the next move_together's stages and
// targets. FakeBench keeps BenchIo's default three-argument measure (once_started, preload, then
// measure), so this checks what is preloaded and when; the order on the wire (every READ? sent,
// the target written, then the replies) is checked against the simulator:
// HardwareBenchVsSim.TheNextMoveIsPreparedWhile...
TEST(EngineTogether, TheNextMoveIsPreparedWhileTheMetersIntegrate) {
  EngineRun r("prepared", "paper-3axis.json");
  ASSERT_EQ(r.run().state, RunState::completed);
  const auto calls = r.io.calls();
  std::size_t matched = 0, empty = 0;
  for (const auto& [before, targets] : r.io.preloaded) {
    if (targets.empty()) {
      ++empty;
      continue;
    }
    // The next move_together after the preparation, and its moves.
    std::size_t k = before;
    while (k < calls.size() && calls[k].op != "move_together") ++k;
    ASSERT_LT(k, calls.size()) << "a preparation without a move after it";
    std::vector<std::pair<std::string, double>> moved, wanted;
    for (std::size_t j = k + 1; j < calls.size() && calls[j].op == "move"; ++j)
      moved.emplace_back(calls[j].instrument, calls[j].target_deg);
    for (const StageTarget& t : targets) wanted.emplace_back(t.stage, t.target_deg);
    EXPECT_EQ(moved, wanted) << "preparation " << matched + empty;
    // No homing in between (it would make the move start afresh): the preparation is the
    // one the move after it uses.
    for (std::size_t j = before; j < k; ++j) EXPECT_NE(calls[j].op, "home");
    ++matched;
  }
  // One at each of the 108 positions (the last one prepares the park), and the park's settle
  // prepares nothing: nothing moves after it.
  EXPECT_EQ(matched, 108u);
  EXPECT_EQ(empty, 1u);
}

// A position's reading and progress events (and its readings.csv row) come once the next move
// is commanded, not between the reading's journal record and the command
// (run/held_until_bench_busy.hpp): when the move to position n + 1 is commanded, n readings are
// journaled and n - 1 published (n where another record came in between: a sweep's
// calibration, or the second leg of an approach).
TEST(EngineTogether, APositionsEventsComeOnceTheNextMoveIsCommanded) {
  EngineRun r("deferred", "paper-3axis.json");
  std::vector<std::pair<std::size_t, std::size_t>> at_command;  // (journaled, published)
  r.io.on_commanded = [&] {
    std::size_t published = 0;
    for (const Event& e : r.events.wait_after(0, std::chrono::milliseconds(0)))
      published += e.type == "reading";
    at_command.emplace_back(r.records_of("reading").size(), published);
  };
  ASSERT_EQ(r.run().state, RunState::completed);
  ASSERT_EQ(at_command.size(), 109u + 3u);  // each position's move, 3 approach legs, the park
  std::size_t deferred = 0;
  for (const auto& [journaled, published] : at_command) {
    EXPECT_LE(published, journaled);
    EXPECT_GE(published + 1, journaled) << "at the move after reading " << journaled;
    deferred += published + 1 == journaled;
  }
  EXPECT_GE(deferred, 100u);
  std::size_t published = 0;
  for (const Event& e : r.events.wait_after(0, std::chrono::milliseconds(0)))
    published += e.type == "reading";
  EXPECT_EQ(published, 108u) << "the last position's events at the end";
}

// In a dwell the positions have no move between them: a reading's events are held only until
// the next integration is about to start, not until the next move (the park).
TEST(EngineTogether, ADwellReadingsEventsComeBeforeTheNextIntegration) {
  EngineRun r("dwell-events", "noise-dwell.json");
  r.sequence = sequences::parse_sequence(R"({"schema": "calbench.sequence/1", "name": "dwells",
    "meter": {"range_v": 10, "nplc": 1, "samples_per_position": 5},
    "steps": [{"type": "home"}, {"type": "move", "stage": "sweep", "position_deg": 0},
              {"type": "dwell", "readings": 5, "channels": ["u_x", "u_y", "u_z"]},
              {"type": "dwell", "readings": 5, "channels": ["u_x", "u_y", "u_z"]},
              {"type": "dwell", "readings": 5, "channels": ["u_x", "u_y", "u_z"]},
              {"type": "park"}]})",
                                         "dwells.json", r.bench);
  std::vector<std::pair<std::size_t, std::size_t>> at_measure;  // (journaled, published)
  r.io.hook = [&](const std::string& op, const std::string& instrument) {
    if (op != "measure" || instrument != "dmm-x") return;
    std::size_t published = 0;
    for (const Event& e : r.events.wait_after(0, std::chrono::milliseconds(0)))
      published += e.type == "reading";
    at_measure.emplace_back(r.records_of("reading").size(), published);
  };
  ASSERT_EQ(r.run().state, RunState::completed);
  ASSERT_EQ(at_measure.size(), 3u);
  for (const auto& [journaled, published] : at_measure)
    EXPECT_EQ(published, journaled) << "at the integration after reading " << journaled;
}

}  // namespace
}  // namespace calbench::daemon::testing
