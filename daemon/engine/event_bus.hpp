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
#include <vector>

#include "calbench/records/events.hpp"

namespace calbench::daemon {

// An event's data is kept as its JSON text, made once: a stream sends it as it is, the window
// holds a line rather than a tree (a sweep's calibration is some 0.6 MB of text for 3240
// positions and several times that as nlohmann::json), and copies share it.
struct Event {
  std::uint64_t id = 0;
  // The engine's (records/events.hpp) and the manager's: submitted, started, queue.
  std::string type;
  std::shared_ptr<const std::string> text;  // the data, one line of JSON
  nlohmann::json data() const;              // parsed (subscribers in the daemon)
};

class EventBus {
 public:
  explicit EventBus(std::size_t window = 2000) : window_(window) {}

  void publish(records::EventBody event);
  // The manager's own events (submitted, started, queue), which are not records of a run.
  void publish(std::string type, nlohmann::json data);
  // Events after `after_id`, waiting up to `timeout` for one to come; empty on time-out or close.
  std::vector<Event> wait_after(std::uint64_t after_id, std::chrono::milliseconds timeout);
  std::uint64_t last_id() const;
  void close();  // wakes every waiter for good (daemon shutdown)

 private:
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  std::deque<Event> events_;
  std::size_t window_;
  std::uint64_t next_id_ = 1;
  bool closed_ = false;
};

}  // namespace calbench::daemon
