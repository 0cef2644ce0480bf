// Events for GET /api/v1/events: numbered, kept in a bounded window, waited for without polling.
// What is published is a typed event (records/events.hpp); its JSON is made once, here, by the
// records library, and every stream sends that text.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstdint>
#include <deque>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <span>
#include <stop_token>
#include <string>
#include <string_view>
#include <vector>

#include "calbench/records/events.hpp"

namespace calbench::daemon {

// An event's data is kept as its JSON text, made once: a stream sends it as it is, the window
// holds a line rather than a tree, and copies share it. A calibration event does not copy the
// calibration either (it grows with the run): it shares the run's calibration text.
struct Event {
  std::uint64_t id = 0;
  // The engine's (records/events.hpp) and the manager's: submitted, started, queue.
  std::string type;
  std::shared_ptr<const std::string> text;  // the data, one line of JSON (but see calibration)
  // When set, the data is `text` with this calibration's text as its first member,
  // "calibration" (the place nlohmann's sorted keys give it).
  std::shared_ptr<const std::string> calibration;

  std::vector<std::string_view> pieces() const;  // the data's text, in order
  std::string joined() const;                    // the data's text in one string
  nlohmann::json data() const;                   // parsed (subscribers in the daemon)
  // Parsed (jsonio's limits) with the calibration this event shares (`calibration`) cut to the
  // members `calibration_members` lists for each depth (jsonio::parse_members), for a
  // subscriber that reads a few of its values: a tree of a few kB whatever the calibration's
  // size, its budgets never built. A calibration inside `text` itself is parsed whole.
  nlohmann::json summary(std::span<const std::vector<std::string_view>> calibration_members) const;
};

// A subscriber's reader of the bus that takes events in batches: once it has taken a batch, it
// lets gather_time pass before it waits again, so that what is published meanwhile (a
// position's states, reading and progress) comes as one batch and publish(), finding nobody
// waiting, wakes no thread. Every event still reaches the subscriber, at most that much later.
class EventBatches {
 public:
  static constexpr std::chrono::milliseconds gather_time{5};
  explicit EventBatches(class EventBus& bus) : bus_(bus) {}
  // EventBus::wait_after, after the gather time when the previous call returned events;
  // `gather` false skips it (a last round before stopping).
  std::vector<Event> wait_after(std::uint64_t after_id, std::chrono::milliseconds timeout,
                                bool gather = true);
  // The same without a time-out: until an event comes, the bus closes or `stop` is requested.
  std::vector<Event> wait_after(std::uint64_t after_id, std::stop_token stop, bool gather = true);

 private:
  EventBus& bus_;
  bool took_events_ = false;
};

class EventBus {
 public:
  // The last `window` events are kept for a stream that comes back with Last-Event-ID: 1000
  // is some 250 positions (each has its moving and measuring states, its reading and its
  // progress), minutes of a real bench.
  explicit EventBus(std::size_t window = 1000) : window_(window) {}

  void publish(records::EventBody event);
  // A calibration event for a calibration already made as compact JSON text (null: none yet).
  void publish_calibration(std::string run, std::size_t step,
                           std::shared_ptr<const std::string> calibration_text);
  // The manager's own events (submitted, started, queue), which are not records of a run.
  void publish(std::string type, nlohmann::json data);
  // Events after `after_id`, waiting up to `timeout` for one to come; empty on time-out or close.
  std::vector<Event> wait_after(std::uint64_t after_id, std::chrono::milliseconds timeout);
  // Events after `after_id`, waiting until one comes, the bus closes or `stop` is requested:
  // each of these wakes the waiter, no time-out does. Empty when closed or stopped (the events
  // there were are returned first).
  std::vector<Event> wait_after(std::uint64_t after_id, std::stop_token stop);
  std::uint64_t last_id() const;
  bool closed() const;
  void close();  // wakes every waiter for good (daemon shutdown)

 private:
  void push(Event event);
  std::vector<Event> after_locked(std::uint64_t after_id) const;
  mutable std::mutex mutex_;
  std::condition_variable_any changed_;  // _any: its waits take a stop_token
  std::deque<Event> events_;
  std::size_t window_;
  std::uint64_t next_id_ = 1;
  bool closed_ = false;
};

}  // namespace calbench::daemon
