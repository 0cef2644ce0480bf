#include "calbench/simulator/event_loop.hpp"

#include <poll.h>
#include <signal.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include <spdlog/spdlog.h>
#include <algorithm>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <optional>
#include <stdexcept>
#include <vector>

namespace calbench::simulator {

timespec EventLoop::poll_timeout(double wait_s) {
  // To the microsecond, rounded up: poll()'s whole milliseconds woke a reply due in 200.3 ms
  // at 201 ms, a meter's READ? late by half a millisecond on average.
  if (!(wait_s > 0)) return {0, 0};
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
}

EventLoop::~EventLoop() {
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
    std::optional<timespec> timeout;
    if (!deadlines_.empty()) timeout = poll_timeout(deadlines_.begin()->first - now_s());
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
