// The engine's heartbeat (calbenchd feeds systemd's watchdog from it): at least once per
// position, and every interval while the engine waits.
#include <gtest/gtest.h>

#include <atomic>
#include <thread>

#include "fake_bench.hpp"
#include "test_time.hpp"

namespace calbench::daemon::testing {
namespace {

TEST(EngineHeartbeat, BeatsAtLeastOncePerPosition) {
  EngineRun r("heartbeat-positions");
  std::atomic<int> beats{0};
  CampaignOptions options;
  options.heartbeat = [&] { ++beats; };
  options.heartbeat_interval_s = 3600;  // only the per-position beats count here
  const RunSnapshot s = r.run(false, options);
  ASSERT_EQ(s.state, RunState::completed) << s.last_error;
  EXPECT_GE(beats.load(), 18) << "quick-check has 18 positions";
}

TEST(EngineHeartbeat, BeatsWhileAPausedRunWaits) {
  EngineRun r("heartbeat-pause");
  std::atomic<int> beats{0};
  CampaignOptions options;
  options.heartbeat = [&] { ++beats; };
  options.heartbeat_interval_s = 0.01;
  // Paused before it starts: it waits at its first action.
  r.campaign = r.make_campaign(options);
  r.campaign->pause();
  r.campaign->start();
  const auto deadline =
      std::chrono::steady_clock::now() + test_support::within(std::chrono::seconds(10));
  while (r.campaign->snapshot().state != RunState::paused &&
         std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(2));
  ASSERT_EQ(r.campaign->snapshot().state, RunState::paused);
  const int at_pause = beats.load();
  std::this_thread::sleep_for(std::chrono::milliseconds(300));
  const int during = beats.load() - at_pause;
  const std::size_t done = r.campaign->snapshot().done;
  EXPECT_GE(during, 5) << "every 10 ms over 300 ms, with room for a loaded machine";
  EXPECT_EQ(r.campaign->snapshot().done, done) << "nothing measured while paused";
  EXPECT_TRUE(r.campaign->resume());
  r.campaign->join();
  EXPECT_EQ(r.campaign->snapshot().state, RunState::completed);
}

}  // namespace
}  // namespace calbench::daemon::testing
