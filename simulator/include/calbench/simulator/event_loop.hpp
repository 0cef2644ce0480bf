// One thread, one ppoll(): readable descriptors and deadlines. Every endpoint of the simulator
// lives on it, so no state is shared across threads and nothing polls busily: ppoll() sleeps
// until a descriptor is readable or the next deadline.
#pragma once

#include <time.h>

#include <cstdint>
#include <functional>
#include <map>
#include <set>

namespace calbench::simulator {

class EventLoop {
 public:
  using Callback = std::function<void()>;
  using Clock = std::function<double()>;  // seconds, the bench's clock
  using TimerId = std::uint64_t;

  // Blocks SIGTERM and SIGINT for the process and reads them through a signalfd.
  explicit EventLoop(Clock clock);
  ~EventLoop();
  EventLoop(const EventLoop&) = delete;
  EventLoop& operator=(const EventLoop&) = delete;

  void watch(int fd, Callback on_readable);
  void unwatch(int fd);
  TimerId at(double when_s, Callback callback);
  void cancel(TimerId id);
  double now_s() const { return clock_(); }

  // Runs until stop(); SIGTERM and SIGINT stop it too.
  void run();
  void stop() { running_ = false; }

  // The ppoll() timeout for a deadline wait_s seconds away: to the microsecond, never early,
  // zero when it is due.
  static timespec poll_timeout(double wait_s);

 private:
  Clock clock_;
  std::map<int, Callback> watched_;
  std::multimap<double, TimerId> deadlines_;
  std::map<TimerId, std::pair<double, Callback>> timers_;
  TimerId next_id_ = 1;
  bool running_ = false;
  int signal_fd_ = -1;
};

}  // namespace calbench::simulator
