// The waits that end on time: a far deadline's wait wakes once ahead of it, never ends before
// it, and a notify ends it in either step.
#include "calbench/instruments/on_time_wait.hpp"

#include <gtest/gtest.h>

#include <chrono>
#include <condition_variable>
#include <mutex>
#include <thread>

namespace ci = calbench::instruments;
using Clock = std::chrono::steady_clock;
using namespace std::chrono_literals;

TEST(OnTimeWait, OnlyAFarDeadlineIsWokenAhead) {
  const Clock::time_point now{};
  EXPECT_EQ(ci::first_wake(now, now + 50ms), now + 50ms - ci::wake_ahead);
  EXPECT_EQ(ci::first_wake(now, now + ci::far_deadline + 1us),
            now + ci::far_deadline + 1us - ci::wake_ahead);
  EXPECT_EQ(ci::first_wake(now, now + ci::far_deadline), now + ci::far_deadline);
  EXPECT_EQ(ci::first_wake(now, now + 100us), now + 100us);
  EXPECT_EQ(ci::first_wake(now, now - 1ms), now - 1ms);  // already past: at once
  EXPECT_LT(ci::wake_ahead, ci::far_deadline);
}

TEST(OnTimeWait, NeverEndsBeforeItsDeadlineFarOrNear) {
  std::mutex m;
  std::condition_variable cv;
  for (const auto wait : {20ms, 3ms, 1ms}) {
    std::unique_lock lock(m);
    const auto deadline = Clock::now() + wait;
    EXPECT_FALSE(ci::wait_until_on_time(cv, lock, deadline, [] { return false; }));
    EXPECT_GE(Clock::now(), deadline) << std::chrono::duration<double>(wait).count() << " s";
  }
}

TEST(OnTimeWait, ANotifyEndsItAtOnceInTheFirstStepAndTheDoneConditionIsChecked) {
  std::mutex m;
  std::condition_variable cv;
  bool done = false;
  std::thread notifier([&] {
    std::this_thread::sleep_for(10ms);
    {
      std::lock_guard g(m);
      done = true;
    }
    cv.notify_all();
  });
  std::unique_lock lock(m);
  const auto deadline = Clock::now() + 60s;
  EXPECT_TRUE(ci::wait_until_on_time(cv, lock, deadline, [&] { return done; }));
  EXPECT_LT(Clock::now(), deadline);
  lock.unlock();
  notifier.join();
  // Done before it starts: true at once, also for a deadline already past.
  lock.lock();
  EXPECT_TRUE(ci::wait_until_on_time(cv, lock, Clock::now() + 60s, [&] { return done; }));
  EXPECT_TRUE(ci::wait_until_on_time(cv, lock, Clock::now() - 1s, [&] { return done; }));
}

// The second step (the last wake_ahead before the deadline) asks `done` again before it
// sleeps: a condition that turned true while the first step timed out ends the wait there.
TEST(OnTimeWait, TheLastStepAsksTheConditionAgain) {
  std::mutex m;
  std::condition_variable cv;
  int asked = 0;
  std::unique_lock lock(m);
  const auto deadline = Clock::now() + 50ms;
  const auto first = ci::first_wake(Clock::now(), deadline);
  // Asked at the first step's start and at its time-out (false both times), then at the
  // second step's start.
  EXPECT_TRUE(ci::wait_until_on_time(cv, lock, deadline, [&] { return ++asked >= 3; }));
  EXPECT_EQ(asked, 3);
  EXPECT_GE(Clock::now(), first);
}
