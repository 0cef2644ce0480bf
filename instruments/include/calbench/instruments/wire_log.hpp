// The wire log: every command sent to and every reply read from an instrument, with a
// timestamp, plus events (timeouts, device clears, reconnects). A run attaches one log to all
// its instruments and writes it out (wire.log) or streams it through a sink.
#pragma once

#include <chrono>
#include <cstddef>
#include <functional>
#include <mutex>
#include <string>
#include <string_view>
#include <vector>

namespace calbench::instruments {

enum class WireDirection : char { sent = '>', received = '<', event = '!' };

struct WireLogEntry {
  std::chrono::system_clock::time_point time;
  std::string instrument;
  WireDirection direction = WireDirection::event;
  std::string text;
};

// "2026-12-14T04:27:30.123456Z meter-x > *IDN?"; control characters are escaped (\x03).
std::string format(const WireLogEntry& entry);

// Thread safe: several instruments on several threads may share one log.
class WireLog {
 public:
  using Sink = std::function<void(const WireLogEntry&)>;

  // Keeps at most capacity entries in memory (oldest dropped); a sink sees every entry.
  explicit WireLog(std::size_t capacity = 100000);

  void set_sink(Sink sink);
  void record(std::string_view instrument, WireDirection direction, std::string_view text);
  std::vector<WireLogEntry> entries() const;
  std::vector<WireLogEntry> take();  // returns the kept entries and forgets them
  std::size_t dropped() const;

 private:
  mutable std::mutex mutex_;
  std::size_t capacity_;
  std::size_t dropped_ = 0;
  std::vector<WireLogEntry> entries_;
  Sink sink_;
};

}  // namespace calbench::instruments
