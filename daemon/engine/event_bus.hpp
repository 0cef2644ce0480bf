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
#include <string>
#include <string_view>
#include <vector>

#include "calbench/records/events.hpp"

namespace calbench::daemon {

// An event's data is kept as its JSON text, made once: a stream sends it as it is, the window
// holds a line rather than a tree, and copies share it. A calibration event does not copy the
// calibration either (some 0.34 MB of text at 3240 positions, several times that as a tree):
// it shares the campaign's text.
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
  // Parsed without the per-position arrays (a calibration's "residuals"), for a subscriber
  // that reads a calibration's summary: a tree of a few kB whatever the run's size.
  nlohmann::json summary() const;
};

class EventBus {
 public:
  // The last `window` events are kept for a stream that comes back with Last-Event-ID: 1000
  // is some 250 positions (each has its moving and measuring states, its reading and its
  // progress), minutes of a real bench, and 0.28 MB at about 280 bytes an event.
  explicit EventBus(std::size_t window = 1000) : window_(window) {}

  // A subscriber that has just taken a batch lets this much time pass before it waits again:
  // what is published meanwhile (at --time-scale 0 some five events a millisecond: a position's
  // states, reading and progress) comes as one batch, and publish(), finding nobody waiting,
  // wakes no thread. A wake costs the engine some 25 us between two instrument exchanges on a
  // 2-core machine, and each woken subscriber takes a core from the engine and the simulator.
  // Every event still reaches every subscriber, at most this much later (5 ms: the end of a
  // run reaches a client that follows it no later than the time a position's fdatasync takes,
  // and at time scale 0 a batch still holds some 35 events).
  static constexpr std::chrono::milliseconds gather_time{5};

  void publish(records::EventBody event);
  // A calibration event for a calibration already made as compact JSON text (null: none yet).
  void publish_calibration(std::string run, std::size_t step,
                           std::shared_ptr<const std::string> calibration_text);
  // The manager's own events (submitted, started, queue), which are not records of a run.
  void publish(std::string type, nlohmann::json data);
  // Events after `after_id`, waiting up to `timeout` for one to come; empty on time-out or close.
  std::vector<Event> wait_after(std::uint64_t after_id, std::chrono::milliseconds timeout);
  std::uint64_t last_id() const;
  void close();  // wakes every waiter for good (daemon shutdown)

 private:
  void push(Event event);
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<Event> events_;
  std::size_t window_;
  std::uint64_t next_id_ = 1;
  bool closed_ = false;
};

}  // namespace calbench::daemon
