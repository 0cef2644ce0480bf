#include "calbench/simulator/event_loop.hpp"

#include <poll.h>
#include <signal.h>
#include <sys/signalfd.h>
#include <unistd.h>

#include <spdlog/spdlog.h>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <stdexcept>
#include <vector>

namespace calbench::simulator {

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
    int timeout_ms = -1;
    if (!deadlines_.empty()) {
      const double wait_s = deadlines_.begin()->first - now_s();
      timeout_ms = wait_s <= 0 ? 0 : static_cast<int>(std::ceil(wait_s * 1000.0));
    }
    fds.clear();
    for (const auto& [fd, cb] : watched_) fds.push_back({fd, POLLIN, 0});
    const int n = poll(fds.data(), fds.size(), timeout_ms);
    if (n < 0) {
      if (errno == EINTR) continue;
      throw std::runtime_error(std::string("poll: ") + std::strerror(errno));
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
