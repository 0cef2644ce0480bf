// The engine's one bounded retry: backoff in real seconds, a budget, every attempt journaled,
// a stage re-homed when its drive forgot its home, abort and shutdown ending the wait at once.
#include <gtest/gtest.h>

#include <thread>

#include "fake_bench.hpp"

namespace calbench::daemon::testing {
namespace {

using nlohmann::json;
using std::chrono::duration;
using std::chrono::steady_clock;

double seconds_between(steady_clock::time_point a, steady_clock::time_point b) {
  return duration<double>(b - a).count();
}

TEST(EngineRetry, ReconnectsAreSpacedByAnExponentialBackoff) {
  EngineRun r("backoff");
  int measures = 0, refusals = 0;
  r.io.hook = [&](const std::string& op, const std::string& instrument) {
    if (op == "measure" && instrument == "dmm-x" && ++measures == 4)
      throw BenchFault("dmm-x: no reply to READ? within 1 s", "dmm-x", "READ?", true);
    // The meter's server restarting: the connection is refused four times.
    if (op == "recover" && instrument == "dmm-x" && refusals < 4) {
      ++refusals;
      throw BenchFault("dmm-x: connection refused", "dmm-x", "connect", true);
    }
  };
  const RunSnapshot s = r.run();
  ASSERT_EQ(s.state, RunState::completed) << s.last_error;
  EXPECT_EQ(r.times_measured().size(), 18u);

  std::vector<steady_clock::time_point> failed_measure, recovers;
  int n = 0;
  for (const Call& c : r.io.calls()) {
    if (c.op == "measure" && c.instrument == "dmm-x" && ++n == 4) failed_measure.push_back(c.at);
    if (c.op == "recover") recovers.push_back(c.at);
  }
  ASSERT_EQ(failed_measure.size(), 1u);
  ASSERT_EQ(recovers.size(), 5u);
  // 0.05 s, then 0.1, 0.2, 0.4, 0.8 s between the attempts (a little slack below for the clock).
  EXPECT_GE(seconds_between(failed_measure[0], recovers[0]), 0.049);
  double expected = 0.1;
  for (std::size_t i = 1; i < recovers.size(); ++i, expected *= 2)
    EXPECT_GE(seconds_between(recovers[i - 1], recovers[i]), expected - 0.001) << "gap " << i;
  EXPECT_LT(seconds_between(failed_measure[0], recovers.back()), 5.0);

  // Every attempt journaled: the measurement, then each refused reconnect.
  const auto faults = r.records_of("fault");
  ASSERT_EQ(faults.size(), 5u);
  EXPECT_EQ(faults[0]["command"], "READ?");
  EXPECT_EQ(faults[0]["phase"], "measure");
  EXPECT_EQ(faults[0]["retry_in_s"], 0.05);
  for (std::size_t i = 1; i < faults.size(); ++i) {
    EXPECT_EQ(faults[i]["command"], "connect");
    EXPECT_EQ(faults[i]["phase"], "recover");
    EXPECT_EQ(faults[i]["instrument"], "dmm-x");
    EXPECT_EQ(faults[i]["attempt"], 1) << "a refused connection is not an attempt";
    EXPECT_EQ(faults[i]["position"], faults[0]["position"]);
  }
}

TEST(EngineRetry, APersistentFaultFailsNamingTheInstrumentTheCommandAndTheFirstError) {
  EngineRun r("persistent");
  int measures = 0;
  r.io.hook = [&](const std::string& op, const std::string& instrument) {
    if (op == "measure" && instrument == "dmm-y" && ++measures >= 5)
      throw BenchFault(
          measures == 5 ? "dmm-y: no reply to READ? within 1 s" : "dmm-y: garbled reply to READ?",
          "dmm-y", "READ?", true);
  };
  const RunSnapshot s = r.run();
  EXPECT_EQ(s.state, RunState::failed);
  EXPECT_EQ(s.last_error.rfind("dmm-y (READ?): dmm-y: no reply to READ? within 1 s", 0), 0u)
      << s.last_error;
  EXPECT_NE(s.last_error.find("3 attempts"), std::string::npos) << s.last_error;
  EXPECT_NE(s.last_error.find("last: dmm-y (READ?): dmm-y: garbled reply"), std::string::npos)
      << s.last_error;
  const auto faults = r.records_of("fault");
  ASSERT_EQ(faults.size(), 3u);
  for (int i = 0; i < 3; ++i) EXPECT_EQ(faults[std::size_t(i)]["attempt"], i + 1);
  const auto end = r.records().back();
  EXPECT_EQ(end["type"], "end");
  EXPECT_EQ(end["error"], s.last_error);
}

TEST(EngineRetry, ANonRetryableFaultFailsAtOnce) {
  EngineRun r("refused");
  r.io.hook = [&](const std::string& op, const std::string& instrument) {
    if (op == "configure" && instrument == "dmm-z")
      throw BenchFault("dmm-z: error -222 data out of range", "dmm-z", "CONF:VOLT:DC 10", false);
  };
  const RunSnapshot s = r.run();
  EXPECT_EQ(s.state, RunState::failed);
  EXPECT_EQ(r.io.count("recover"), 0);
  EXPECT_EQ(r.records_of("fault").size(), 1u);
  EXPECT_NE(s.last_error.find("dmm-z (CONF:VOLT:DC 10)"), std::string::npos) << s.last_error;
}

TEST(EngineRetry, AOneOffFaultAtOpenIsRetriedAndJournaled) {
  EngineRun r("open");
  int opens = 0;
  r.io.hook = [&](const std::string& op, const std::string&) {
    if (op == "open" && ++opens == 1)
      throw BenchFault("dmm-x: garbled reply to *IDN?", "dmm-x", "*IDN?", true);
  };
  EXPECT_EQ(r.run().state, RunState::completed);
  const auto faults = r.records_of("fault");
  ASSERT_EQ(faults.size(), 1u);
  EXPECT_EQ(faults[0]["phase"], "open");
  EXPECT_EQ(faults[0]["command"], "*IDN?");
  EXPECT_EQ(faults[0]["position"], 0) << "a meter fault names the position it delayed";
  EXPECT_EQ(r.io.count("recover"), 1);
}

TEST(EngineRetry, AStageThatLostItsHomeIsReHomedBeforeTheNextMove) {
  EngineRun r("rehome");
  int moves = 0;
  r.io.hook = [&](const std::string& op, const std::string& instrument) {
    if (op == "move" && instrument == "sweep" && ++moves == 5) {
      r.io.forget_home("sweep");  // the drive restarted
      throw BenchFault("sweep: connection reset", "sweep", "read 0x0000 (position)", true);
    }
  };
  const RunSnapshot s = r.run();
  ASSERT_EQ(s.state, RunState::completed) << s.last_error;
  const auto calls = r.io.calls();
  std::size_t recover = calls.size();
  for (std::size_t i = 0; i < calls.size(); ++i)
    if (calls[i].op == "recover") recover = i;
  ASSERT_LT(recover, calls.size());
  std::vector<std::string> after;
  for (std::size_t i = recover; i < calls.size() && after.size() < 5; ++i)
    if (calls[i].instrument == "sweep") after.push_back(calls[i].op);
  EXPECT_EQ(after, (std::vector<std::string>{"recover", "set_motion", "homed", "home", "move"}));
  const auto rehome = r.records_of("rehome");
  ASSERT_EQ(rehome.size(), 1u);
  EXPECT_EQ(rehome[0]["stage"], "sweep");
  const auto faults = r.records_of("stage_fault");
  ASSERT_EQ(faults.size(), 1u);
  EXPECT_EQ(faults[0]["command"], "read 0x0000 (position)");
  EXPECT_EQ(r.times_measured().size(), 18u);
  for (const auto& reading : r.records_of("reading"))
    EXPECT_NEAR(reading["measured_deg"]["sweep"].get<double>(),
                reading["commanded_deg"]["sweep"].get<double>(), 1e-9);
}

TEST(EngineRetry, TheBudgetBoundsAnInstrumentThatNeverComesBack) {
  EngineRun r("budget");
  r.io.hook = [&](const std::string& op, const std::string& instrument) {
    if (op == "measure" && instrument == "dmm-x")
      throw BenchFault("dmm-x: connection lost", "dmm-x", "READ?", true);
    if (op == "recover") throw BenchFault("dmm-x: connection refused", "dmm-x", "connect", true);
  };
  CampaignOptions o;
  o.retry_budget_s = 0.5;
  const auto t0 = steady_clock::now();
  const RunSnapshot s = r.run(false, o);
  const double took = seconds_between(t0, steady_clock::now());
  EXPECT_EQ(s.state, RunState::failed);
  EXPECT_NE(s.last_error.find("retry budget of 0.5 s spent"), std::string::npos) << s.last_error;
  EXPECT_NE(s.last_error.find("dmm-x (READ?): dmm-x: connection lost"), std::string::npos);
  EXPECT_GE(took, 0.3);  // 0.05 + 0.1 + 0.2 waited, the next 0.4 would overrun
  EXPECT_LT(took, 3.0);
  EXPECT_EQ(r.io.count("recover"), 3);
}

class InterruptBackoff : public ::testing::TestWithParam<bool> {};

TEST_P(InterruptBackoff, EndsTheWaitAtOnce) {
  const bool abort = GetParam();
  EngineRun r(abort ? "backoff-abort" : "backoff-shutdown");
  std::atomic<bool> faulted{false};
  r.io.hook = [&](const std::string& op, const std::string& instrument) {
    if (op == "measure" && instrument == "dmm-x") {
      faulted = true;
      throw BenchFault("dmm-x: no reply", "dmm-x", "READ?", true);
    }
  };
  CampaignOptions o;
  o.backoff_initial_s = 60;
  o.backoff_max_s = 60;
  o.retry_budget_s = 600;
  r.run(false, o, false);
  while (!faulted) std::this_thread::sleep_for(std::chrono::milliseconds(5));
  std::this_thread::sleep_for(std::chrono::milliseconds(50));
  const auto t0 = steady_clock::now();
  if (abort)
    r.campaign->abort();
  else
    r.campaign->shut_down();
  r.campaign->join();
  EXPECT_LT(seconds_between(t0, steady_clock::now()), 1.0);
  EXPECT_EQ(r.campaign->snapshot().state, abort ? RunState::aborted : RunState::interrupted);
  EXPECT_EQ(state_from_journal(typed(r.records())), abort ? RunState::aborted : RunState::interrupted);
  EXPECT_EQ(r.io.count("recover"), 0);
}

INSTANTIATE_TEST_SUITE_P(Engine, InterruptBackoff, ::testing::Values(true, false),
                         [](const auto& info) { return info.param ? "Abort" : "Shutdown"; });

}  // namespace
}  // namespace calbench::daemon::testing
