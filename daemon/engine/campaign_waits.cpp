// The engine's waits: each ends at once on abort and shutdown, and beats the heartbeat.
#include "bench_io.hpp"
#include "calbench/instruments/on_time_wait.hpp"
#include "campaign.hpp"
#include "campaign_retry.hpp"

namespace calbench::daemon {

using campaign_detail::forever_s;
using campaign_detail::Stop;

void Campaign::beat() {
  if (options_.heartbeat) options_.heartbeat();
}

template <class Done>
void Campaign::wait_beating(std::unique_lock<std::mutex>& lock,
                            std::optional<std::chrono::steady_clock::time_point> until, Done done) {
  if (!options_.heartbeat) {
    if (until)
      instruments::wait_until_on_time(wake_, lock, *until, done);
    else
      wake_.wait(lock, done);
    return;
  }
  const auto interval = std::chrono::duration_cast<std::chrono::steady_clock::duration>(
      std::chrono::duration<double>(std::clamp(options_.heartbeat_interval_s, 0.001, 3600.0)));
  for (;;) {
    const auto now = std::chrono::steady_clock::now();
    if (until && now >= *until) return;
    const auto slice = until ? std::min(*until, now + interval) : now + interval;
    // Only the wait's own deadline is kept on time: a heartbeat may come a little late.
    const bool last = until && slice == *until;
    if (last ? instruments::wait_until_on_time(wake_, lock, slice, done)
             : wake_.wait_until(lock, slice, done))
      return;
    lock.unlock();
    beat();
    lock.lock();
  }
}

void Campaign::check_stop() {
  std::lock_guard lock(mutex_);
  if (abort_requested_) throw Stop{RunState::aborted};
}

// Settling: a condition variable, so abort and shutdown end it at once (the position it was
// for is not measured yet, so a shutdown leaves the run resumable there).
void Campaign::interruptible_wait(double seconds) {
  if (!(seconds > 0)) return check_stop();  // NaN too
  std::unique_lock lock(mutex_);
  const auto stop = [&] { return abort_requested_ || shutdown_requested_; };
  if (seconds >= forever_s) {
    wait_beating(lock, std::nullopt, stop);
  } else {
    const auto until = std::chrono::steady_clock::now() +
                       std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                           std::chrono::duration<double>(seconds));
    wait_beating(lock, until, stop);
  }
  if (abort_requested_) throw Stop{RunState::aborted};
  if (shutdown_requested_) throw Stop{RunState::interrupted};
}

void Campaign::start_budget() {
  const double budget = std::min(options_.retry_budget_s, forever_s);
  budget_deadline_ = std::chrono::steady_clock::now() +
                     std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                         std::chrono::duration<double>(std::max(budget, 0.0)));
}

bool Campaign::backoff_wait(double seconds) {
  seconds = std::clamp(seconds, 0.0, forever_s);
  const auto until = std::chrono::steady_clock::now() +
                     std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                         std::chrono::duration<double>(seconds));
  if (until > budget_deadline_) return false;
  std::unique_lock lock(mutex_);
  wait_beating(lock, until, [&] { return abort_requested_ || shutdown_requested_; });
  if (abort_requested_) throw Stop{RunState::aborted};
  if (shutdown_requested_) throw Stop{RunState::interrupted};
  return true;
}

void Campaign::wait_while_paused() {
  std::unique_lock lock(mutex_);
  if (!pause_requested_ || abort_requested_ || shutdown_requested_) return;
  const RunState before = state_;
  lock.unlock();
  io_.preload_moves({});  // the drives are checked again after the pause
  journal(records::Pause{});
  set_state(RunState::paused);
  lock.lock();
  wait_beating(lock, std::nullopt,
               [&] { return !pause_requested_ || abort_requested_ || shutdown_requested_; });
  lock.unlock();
  journal(records::Resume{});
  set_state(before);
}

void Campaign::await_operator(const PlannedAction& a) {
  const std::string& message = plan_.message_of(a);
  journal(records::Prompt{a.step, message});
  {
    std::lock_guard lock(mutex_);
    ack_pending_ = true;
    acked_ = false;
  }
  set_state(RunState::waiting_for_operator);
  recorder_->live(records::PromptEvent{id_, a.step, message});
  std::unique_lock lock(mutex_);
  wait_beating(lock, std::nullopt,
               [&] { return acked_ || abort_requested_ || shutdown_requested_; });
  ack_pending_ = false;
  if (abort_requested_) throw Stop{RunState::aborted};
  if (!acked_) throw Stop{RunState::interrupted};
  lock.unlock();
  journal(records::Ack{a.step});
}

}  // namespace calbench::daemon
