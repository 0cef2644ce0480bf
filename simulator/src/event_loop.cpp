#include "calbench/simulator/event_loop.hpp"

#include <poll.h>
#include <signal.h>
#include <sys/signalfd.h>
#include <sys/timerfd.h>
#include <unistd.h>

#include <spdlog/spdlog.h>
#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdint>
#include <cstring>
#include <optional>
#include <stdexcept>
#include <vector>

#include "calbench/instruments/on_time_wait.hpp"

namespace calbench::simulator {

timespec EventLoop::poll_timeout(double wait_s) {
  // To the microsecond, rounded up, never early: whole milliseconds would wake a reply up to
  // a millisecond late.
  if (!(wait_s > 0)) return {0, 0};  // NaN too
  const double us = std::ceil(std::min(wait_s, 1e6) * 1e6);
  const auto whole_s = static_cast<std::time_t>(us / 1e6);
  return {whole_s, static_cast<long>(us - static_cast<double>(whole_s) * 1e6) * 1000L};
}

void EventLoop::watch(int fd, Callback on_readable) { watched_[fd] = std::move(on_readable); }

void EventLoop::unwatch(int fd) { watched_.erase(fd); }

EventLoop::TimerId EventLoop::at(double when_s, Callback callback) {
  const TimerId id = next_id_++;
  timers_[id] = {when_s, std::move(callback)};
  deadlines_.emplace(when_s, id);
  return id;
}

void EventLoop::cancel(TimerId id) {
  const auto it = timers_.find(id);
  if (it == timers_.end()) return;
  const auto range = deadlines_.equal_range(it->second.first);
  for (auto d = range.first; d != range.second; ++d)
    if (d->second == id) {
      deadlines_.erase(d);
      break;
    }
  timers_.erase(it);
}

EventLoop::EventLoop(Clock clock) : clock_(std::move(clock)) {
  // Blocked from here on (before any endpoint is announced in the ready file), so that a
  // SIGTERM that comes early still ends in a clean stop rather than the default action.
  sigset_t mask;
  sigemptyset(&mask);
  sigaddset(&mask, SIGTERM);
  sigaddset(&mask, SIGINT);
  if (sigprocmask(SIG_BLOCK, &mask, nullptr) != 0)
    throw std::runtime_error(std::string("sigprocmask: ") + std::strerror(errno));
  signal_fd_ = signalfd(-1, &mask, SFD_CLOEXEC | SFD_NONBLOCK);
  if (signal_fd_ < 0) throw std::runtime_error(std::string("signalfd: ") + std::strerror(errno));
  watch(signal_fd_, [this] {
    signalfd_siginfo info{};
    if (read(signal_fd_, &info, sizeof info) == static_cast<ssize_t>(sizeof info)) {
      spdlog::info("signal {}: stopping", info.ssi_signo);
      stop();
    }
  });
  // The next deadline is a timerfd, not ppoll()'s timeout: the kernel lets a poll timeout
  // fire late in proportion to its length (select_estimate_accuracy), a timerfd by the timer
  // slack only.
  timer_fd_ = timerfd_create(CLOCK_MONOTONIC, TFD_CLOEXEC | TFD_NONBLOCK);
  if (timer_fd_ < 0) throw std::runtime_error(std::string("timerfd: ") + std::strerror(errno));
  watch(timer_fd_, [this] {
    std::uint64_t expirations = 0;
    (void)read(timer_fd_, &expirations, sizeof expirations);  // the deadlines run at the top
  });
}

EventLoop::~EventLoop() {
  if (timer_fd_ >= 0) close(timer_fd_);
  if (signal_fd_ >= 0) close(signal_fd_);
}

void EventLoop::run() {
  running_ = true;
  std::vector<pollfd> fds;
  while (running_) {
    // Deadlines first: a callback may add more, due at once.
    while (running_ && !deadlines_.empty() && deadlines_.begin()->first <= now_s()) {
      const TimerId id = deadlines_.begin()->second;
      deadlines_.erase(deadlines_.begin());
      auto node = timers_.extract(id);
      if (!node.empty()) node.mapped().second();
    }
    if (!running_) break;
    std::optional<timespec> timeout;  // none: until a descriptor (the timerfd among them)
    itimerspec next{};                // zero: disarmed
    if (!deadlines_.empty()) {
      // A far deadline wakes the loop a little ahead of it first (instruments/on_time_wait.hpp:
      // a reply due after a long sleep goes out on time); the top of the loop runs it only
      // when it is due. The loop's seconds as a time point, for first_wake.
      using LoopTime =
          std::chrono::time_point<std::chrono::steady_clock, std::chrono::duration<double>>;
      const LoopTime due{std::chrono::duration<double>(deadlines_.begin()->first - now_s())};
      next.it_value =
          poll_timeout(instruments::first_wake(LoopTime{}, due).time_since_epoch().count());
      if (next.it_value.tv_sec == 0 && next.it_value.tv_nsec == 0) timeout = timespec{0, 0};
    }
    if (timerfd_settime(timer_fd_, 0, &next, nullptr) != 0)
      throw std::runtime_error(std::string("timerfd_settime: ") + std::strerror(errno));
    fds.clear();
    for (const auto& [fd, cb] : watched_) fds.push_back({fd, POLLIN, 0});
    const int n = ppoll(fds.data(), fds.size(), timeout ? &*timeout : nullptr, nullptr);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error(std::string("ppoll: ") + std::strerror(errno));
    }
    for (const pollfd& p : fds) {
      if (!(p.revents & (POLLIN | POLLHUP | POLLERR))) continue;
      const auto it = watched_.find(p.fd);
      if (it == watched_.end()) continue;  // closed by an earlier callback
      Callback cb = it->second;            // the callback may unwatch itself
      cb();
      if (!running_) break;
    }
  }
}

}  // namespace calbench::simulator
