// Waits that must end on time. A thread that sleeps long wakes later after its deadline than
// one that sleeps briefly: the CPU left for a deep idle state (on a virtual machine, the
// virtual CPU halted and its host thread slept), and coming back is paid after the deadline. A
// wait to a far deadline therefore wakes once a little ahead of it and sleeps the rest: one
// wake-up more, never a poll, never an end before the deadline (docs/performance.md: "Waits
// that end on time").
#pragma once

#include <chrono>
#include <condition_variable>
#include <mutex>

namespace calbench::instruments {

// How far ahead of a far deadline the first wake-up is, and how far a deadline must be for it.
inline constexpr std::chrono::microseconds wake_ahead{300};
inline constexpr std::chrono::microseconds far_deadline{2000};

// Where a wait from `now` to `deadline` first wakes: wake_ahead before the deadline when that
// is more than far_deadline away, else the deadline itself.
template <class TimePoint>
TimePoint first_wake(TimePoint now, TimePoint deadline) {
  // Floored to the time point's own unit: a coarser clock wakes a little earlier still.
  return deadline - now > far_deadline
             ? std::chrono::floor<typename TimePoint::duration>(deadline - wake_ahead)
             : deadline;
}

// std::condition_variable::wait_until(lock, deadline, done) in those two steps: true as soon as
// `done` holds (a notify ends either step), false at the deadline with `done` still false.
template <class Clock, class Duration, class Done>
bool wait_until_on_time(std::condition_variable& cv, std::unique_lock<std::mutex>& lock,
                        std::chrono::time_point<Clock, Duration> deadline, Done done) {
  const auto first = first_wake(std::chrono::time_point_cast<Duration>(Clock::now()), deadline);
  if (first < deadline && cv.wait_until(lock, first, done)) return true;
  return cv.wait_until(lock, deadline, done);
}

}  // namespace calbench::instruments
