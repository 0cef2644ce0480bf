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
  return f.lines_for(Event{0, type, std::make_shared<const std::string>(data.dump()), nullptr});
}

// An engine event as the bus carries it: its JSON made by the records library.
std::vector<LogLine> feed(RunLogFormatter& f, const records::EventBody& event) {
  return feed(f, std::string(records::name_of(event)), records::to_json(event));
}

// A calibration event published from the calibration's text carries that text itself (no
// copy) and reads as the event the records library makes; its summary keeps the members asked
// for.
TEST(EventBus, ACalibrationEventSharesItsTextAndReadsAsTheRecordsEvent) {
  const json calibration = {
      {"axes",
       {{"X",
         {{"tumble",
           {{"bias_v", 8.58}, {"residuals", {{{"angle_deg", 0.0}, {"residual_v", 1e-5}}}}}}}}}},
      {"partial", true}};
  EventBus bus;
  const auto text = std::make_shared<const std::string>(calibration.dump());
  bus.publish_calibration("R1", 2, text);
  bus.publish_calibration("R1", 3, nullptr);
  const auto events = bus.wait_after(0, 0ms);
  ASSERT_EQ(events.size(), 2u);
  EXPECT_EQ(events[0].type, "calibration");
  EXPECT_EQ(events[0].calibration.get(), text.get());
  const records::EventBody expected = records::CalibrationEvent{"R1", 2, calibration};
  EXPECT_EQ(events[0].joined(), records::to_json(expected).dump());
  EXPECT_EQ(events[0].data(), records::to_json(expected));
  json summary = calibration;
  summary["axes"]["X"]["tumble"].erase("residuals");
  const std::vector<std::vector<std::string_view>> members = {{}, {}, {}, {"bias_v"}};
  EXPECT_EQ(events[0].summary(members)["calibration"], summary);
  const std::vector<std::vector<std::string_view>> axes_only = {{"axes"}};
  EXPECT_EQ(events[0].summary(axes_only)["calibration"], json({{"axes", calibration["axes"]}}));
  const records::EventBody none = records::CalibrationEvent{"R1", 3, nullptr};
  EXPECT_EQ(events[1].joined(), records::to_json(none).dump());
  EXPECT_FALSE(events[1].calibration);
}

records::ReadingEvent reading(std::size_t position, std::size_t step, calibration::Axis axis,
                              double angle_deg) {
  records::ReadingEvent e;
  e.run = "R1";
  e.position = position;
  e.step = step;
  e.axis = axis;
  e.angle_deg = angle_deg;
  e.commanded_deg = {angle_deg, 0};
  e.measured_deg = {angle_deg + 0.0004, 0};
  e.means_v = {{"u_x", 8.58}, {"u_y", 8.47}, {"u_z", 10.31}};
  return e;
}

records::FaultEvent read_timeout(int attempt, double retry_in_s) {
  records::InstrumentFault fault;
  fault.step = 2;
  fault.position = 35;
  fault.phase = "measure";
  fault.instrument = "dmm-y";
  fault.command = "READ?";
  fault.error = "timeout after 2 s";
  fault.attempt = attempt;
  fault.retryable = true;
  fault.retry_in_s = retry_in_s;
  return {"R1", false, fault};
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
  EXPECT_TRUE(feed(f, records::StateEvent{"R1", "homing", std::nullopt, std::nullopt}).empty());
  EXPECT_EQ(f.status(), "run R1: homing, 0/108 positions");

  // The sweep's axis comes from its readings; the constants from the calibration.
  lines = feed(f, reading(35, 2, calibration::Axis::x, 350.0));
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].level, LogLevel::debug);
  EXPECT_EQ(lines[0].text, "run R1 position 35 (step 2): X 350 deg");
  feed(f, records::ProgressEvent{"R1", 36, 108, 2, 71.6});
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
  const std::string headline =
      "run R1 sweep complete (step 2, axis X, 36/108 positions): paper additive 8.58012 V, "
      "multiplicative 1.58003 V/g; tumble K1 1.58001 +/- 2.1e-05 V/g, bias 8.58121 +/- "
      "0.00013 V, residual rms 0.00012 V";
  {
    // As the daemon publishes it: sharing the calibration's text, budgets and all, of which the
    // line reads only its few values.
    json with_budgets = calibration;
    with_budgets["axes"]["X"]["tumble"]["uncertainty_budget"] = {{"rows", {1, 2, 3}}};
    with_budgets["matrix"] = {{"offset_x_v", 8.5}};
    EventBus bus;
    bus.publish_calibration("R1", 2, std::make_shared<const std::string>(with_budgets.dump()));
    const auto events = bus.wait_after(0, 0ms);
    ASSERT_EQ(events.size(), 1u);
    RunLogFormatter g;
    feed(g, reading(35, 2, calibration::Axis::x, 350.0));
    feed(g, records::ProgressEvent{"R1", 36, 108, 2, 71.6});
    lines = g.lines_for(events[0]);
    ASSERT_EQ(lines.size(), 1u);
    EXPECT_EQ(lines[0].text, headline);
  }
  lines = feed(f, records::CalibrationEvent{"R1", 2, calibration});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].level, LogLevel::info);
  EXPECT_EQ(lines[0].text, headline);

  lines = feed(f, records::StateEvent{"R1", "paused", 3, std::nullopt});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].text, "run R1 paused at 36/108 positions (step 3)");
  lines = feed(f, records::StateEvent{"R1", "moving", 3, std::nullopt});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].text, "run R1 resumed (step 3)");

  lines = feed(f, records::PromptEvent{"R1", 4, "turn the sensor"});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].text, "run R1 waits for the operator (step 4): turn the sensor");
  feed(f, records::StateEvent{"R1", "waiting-for-operator", 4, std::nullopt});
  lines = feed(f, records::StateEvent{"R1", "homing", 5, std::nullopt});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].text, "run R1 acknowledged by the operator (step 4), going on");

  // A retried fault is a warning, the one the engine gives up on an error.
  lines = feed(f, read_timeout(1, 0.05));
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].level, LogLevel::warning);
  EXPECT_EQ(lines[0].text,
            "run R1 fault: dmm-y (READ?) during measure, attempt 1: timeout after 2 s; retrying "
            "in 0.05 s");
  lines = feed(f, read_timeout(3, 0.0));
  EXPECT_EQ(lines.at(0).level, LogLevel::error);
  EXPECT_NE(lines[0].text.find("attempt 3: timeout after 2 s; not retried"), std::string::npos);

  lines = feed(
      f, records::StateEvent{"R1", "failed", std::nullopt, "dmm-y (READ?): timeout after 2 s"});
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
  lines = feed(f, records::StateEvent{"R3", "interrupted", std::nullopt, ""});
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
  // The manager's events without a run, or not objects, say nothing; an engine event the
  // records library cannot read is a warning that names it (it would be an engine defect).
  EXPECT_TRUE(feed(f, "submitted", json::array()).empty());
  EXPECT_TRUE(feed(f, "started", {{"done", 1}}).empty());
  lines = feed(f, "state", json::array());
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].level, LogLevel::warning);
  EXPECT_EQ(lines[0].text.rfind("a state event of the wrong shape is not logged: ", 0), 0u);
  lines = feed(f, "progress", {{"done", 1}});
  ASSERT_EQ(lines.size(), 1u);
  EXPECT_EQ(lines[0].text,
            "a progress event of the wrong shape is not logged: /total: expected a whole number");
  EXPECT_EQ(f.status(), "run R3: starting, 41/108 positions, 1 queued");
}

// A stream coming back with Last-Event-ID catches up on the last 1000 events (docs/http-api.md,
// Events): what a long run's daemon holds of them does not grow past that.
TEST(EventBus, KeepsTheLastThousandEventsByDefault) {
  EventBus bus;
  for (int k = 0; k < 1005; ++k) bus.publish("progress", {{"k", k}});
  const auto kept = bus.wait_after(0, 0ms);
  ASSERT_EQ(kept.size(), 1000u);
  EXPECT_EQ(kept.front().id, 6u);
  EXPECT_EQ(kept.back().id, 1005u);
  EXPECT_EQ(kept.front().data()["k"], 5);
  EXPECT_EQ(bus.wait_after(1000, 0ms).size(), 5u);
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
