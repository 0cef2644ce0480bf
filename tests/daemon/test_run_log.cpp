// The lifecycle log's lines from bus events (daemon/engine/run_log.*), and its subscriber.
#include <gtest/gtest.h>

#include <mutex>

#include "engine/event_bus.hpp"
#include "engine/run_log.hpp"

namespace calbench::daemon {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;

std::vector<LogLine> feed(RunLogFormatter& f, const std::string& type, const json& data) {
  return f.lines_for(Event{0, type, std::make_shared<const std::string>(data.dump())});
}

TEST(RunLogFormatter, EveryStageOfARunIsOneLineWithWhatAnOperatorNeeds) {
  RunLogFormatter f;
  auto lines =
      feed(f, "submitted",
           {{"run", "R1"}, {"total_positions", 108}, {"queued", false}, {"operator", "Smelko"}});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].level, LogLevel::info);
  EXPECT_EQ(lines[0].text, "run R1 submitted: 108 positions, operator Smelko");
  lines =
      feed(f, "started", {{"run", "R1"}, {"resume", false}, {"done", 0}, {"total_positions", 108}});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].text, "run R1 started: 108 positions");
  EXPECT_TRUE(feed(f, "state", {{"run", "R1"}, {"state", "homing"}}).empty());
  EXPECT_EQ(f.status(), "run R1: homing, 0/108 positions");

  // The sweep's axis comes from its readings; the constants from the calibration.
  lines = feed(f, "reading",
               {{"run", "R1"}, {"position", 35}, {"step", 2}, {"axis", "X"}, {"angle_deg", 350.0}});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].level, LogLevel::debug);
  feed(f, "progress", {{"run", "R1"}, {"done", 36}, {"total", 108}, {"step", 2}, {"eta_s", 71.6}});
  EXPECT_EQ(f.status(), "run R1: homing, 36/108 positions, step 2, X 350 deg, ETA 72 s");
  const json calibration = {
      {"partial", true},
      {"positions_used", 36},
      {"positions_planned", 108},
      {"axes",
       {{"X",
         {{"paper", {{"additive_v", 8.58012}, {"multiplicative_v_per_g", 1.58003}}},
          {"tumble",
           {{"scale_factor_v_per_g", 1.58001},
            {"bias_v", 8.58121},
            {"residual_rms_v", 0.00012},
            {"uncertainty", {{"scale_factor_v_per_g", 2.1234e-05}, {"bias_v", 0.000131}}}}}}}}}};
  lines = feed(f, "calibration", {{"run", "R1"}, {"step", 2}, {"calibration", calibration}});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].level, LogLevel::info);
  EXPECT_EQ(lines[0].text,
            "run R1 sweep complete (step 2, axis X, 36/108 positions): paper additive 8.58012 V, "
            "multiplicative 1.58003 V/g; tumble K1 1.58001 +/- 2.1e-05 V/g, bias 8.58121 +/- "
            "0.00013 V, residual rms 0.00012 V");

  lines = feed(f, "state", {{"run", "R1"}, {"state", "paused"}, {"step", 3}});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].text, "run R1 paused at 36/108 positions (step 3)");
  lines = feed(f, "state", {{"run", "R1"}, {"state", "moving"}, {"step", 3}});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].text, "run R1 resumed (step 3)");

  lines = feed(f, "prompt", {{"run", "R1"}, {"step", 4}, {"message", "turn the sensor"}});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].text, "run R1 waits for the operator (step 4): turn the sensor");
  feed(f, "state", {{"run", "R1"}, {"state", "waiting-for-operator"}, {"step", 4}});
  lines = feed(f, "state", {{"run", "R1"}, {"state", "homing"}, {"step", 5}});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].text, "run R1 acknowledged by the operator (step 4), going on");

  // A retried fault is a warning, the one the engine gives up on an error.
  lines = feed(f, "fault",
               {{"run", "R1"},
                {"phase", "measure"},
                {"instrument", "dmm-y"},
                {"command", "READ?"},
                {"error", "timeout after 2 s"},
                {"attempt", 1},
                {"retry_in_s", 0.05}});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].level, LogLevel::warning);
  EXPECT_EQ(lines[0].text,
            "run R1 fault: dmm-y (READ?) during measure, attempt 1: timeout after 2 s; retrying "
            "in 0.05 s");
  lines = feed(f, "fault",
               {{"run", "R1"},
                {"phase", "measure"},
                {"instrument", "dmm-y"},
                {"command", "READ?"},
                {"error", "timeout after 2 s"},
                {"attempt", 3},
                {"retry_in_s", 0.0}});
  EXPECT_EQ(lines.at(0).level, LogLevel::error);
  EXPECT_NE(lines[0].text.find("attempt 3: timeout after 2 s; not retried"), std::string::npos);

  lines = feed(f, "state",
               {{"run", "R1"}, {"state", "failed"}, {"error", "dmm-y (READ?): timeout after 2 s"}});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].level, LogLevel::error);
  EXPECT_EQ(lines[0].text,
            "run R1 ended failed after 36/108 positions: dmm-y (READ?): timeout after 2 s");
  EXPECT_EQ(f.status(), "idle");
}

TEST(RunLogFormatter, QueuedRunsAndResumesAreNamed) {
  RunLogFormatter f;
  auto lines =
      feed(f, "submitted",
           {{"run", "R2"}, {"total_positions", 18}, {"queued", true}, {"queue_position", 0}});
  EXPECT_EQ(lines.at(0).text, "run R2 queued: 18 positions, number 1 in the queue");
  feed(f, "queue", {{"queue", json::array({{{"id", "R2"}}})}});
  EXPECT_EQ(f.status(), "idle, 1 queued");
  lines =
      feed(f, "started", {{"run", "R3"}, {"resume", true}, {"done", 40}, {"total_positions", 108}});
  EXPECT_EQ(lines.at(0).text, "run R3 resuming at 40/108 positions");
  EXPECT_EQ(f.status(), "run R3: starting, 40/108 positions, 1 queued");
  lines = feed(f, "state", {{"run", "R3"}, {"state", "interrupted"}, {"error", ""}});
  EXPECT_EQ(lines.at(0).level, LogLevel::warning);
  EXPECT_EQ(lines[0].text, "run R3 ended interrupted after 40/108 positions");
  // The daemon died under the run and the next one resumed it: a warning that says so.
  lines = feed(f, "started",
               {{"run", "R3"},
                {"resume", true},
                {"done", 41},
                {"total_positions", 108},
                {"auto_resume", 2},
                {"max_auto_resumes", 3}});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].level, LogLevel::warning);
  EXPECT_EQ(lines[0].text,
            "run R3 resuming automatically at 41/108 positions (attempt 2 of 3): calbenchd ended "
            "without stopping it");
  // Events without a run, or not objects, say nothing.
  EXPECT_TRUE(feed(f, "state", json::array()).empty());
  EXPECT_TRUE(feed(f, "progress", {{"done", 1}}).empty());
}

TEST(EventSubscriber, HandsOverEveryEventInOrderAndTheLastOnesOnStop) {
  EventBus bus(4);
  bus.publish("state", {{"before", true}});  // published before it subscribed: not seen
  std::mutex m;
  std::vector<std::uint64_t> seen;
  std::uint64_t lost = 0;
  {
    EventSubscriber s(
        bus,
        [&](const Event& e) {
          std::lock_guard lock(m);
          seen.push_back(e.id);
        },
        [&](std::uint64_t n) { lost += n; });
    for (int k = 0; k < 3; ++k) bus.publish("progress", {{"k", k}});
    s.stop();
  }
  EXPECT_EQ(seen, (std::vector<std::uint64_t>{2, 3, 4}));
  EXPECT_EQ(lost, 0u);
}

}  // namespace
}  // namespace calbench::daemon
