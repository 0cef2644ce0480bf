// The wire log: every command sent to and every reply read from an instrument, with a
// timestamp, plus events (timeouts, device clears, reconnects). A run attaches one log to all
// its instruments. The daemon streams every entry to a size-rotated file (WireLogFile) and
// keeps no history in memory; a small bounded ring is there for tests and tools that read
// the entries back.
#pragma once

#include <chrono>
#include <cstddef>
#include <cstdint>
#include <filesystem>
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

  // Keeps the newest `capacity` entries in a ring (O(1) per entry, the oldest overwritten);
  // capacity 0 keeps none. A sink sees every entry.
  explicit WireLog(std::size_t capacity = 4096);

  void set_sink(Sink sink);
  void record(std::string_view instrument, WireDirection direction, std::string_view text);
  std::vector<WireLogEntry> entries() const;  // oldest first
  std::vector<WireLogEntry> take();           // returns the kept entries and forgets them
  std::size_t dropped() const;                // entries no longer (or never) kept
  std::size_t capacity() const { return capacity_; }

 private:
  std::vector<WireLogEntry> ordered() const;

  mutable std::mutex mutex_;
  const std::size_t capacity_;
  std::size_t dropped_ = 0;
  std::vector<WireLogEntry> ring_;  // grows to capacity_, then wraps at next_
  std::size_t next_ = 0;
  Sink sink_;
};

// DIR/wire.log on disk: one format() line per entry, appended as it happens (one write(2) per
// line, so a crash loses nothing already logged), rotated by size: when the next line would
// take the file past max_bytes, wire.log becomes wire.log.1, .1 becomes .2 and so on, and the
// oldest (wire.log.<files-1>) is deleted, so at most files x max_bytes stay on the disk.
// Files are created with mode 0640. Thread safe. Never throws after construction: a failed
// write (disk full) is counted and the next entry tries again, because the instrument
// exchange that is being logged must not fail for its log.
class WireLogFile {
 public:
  static constexpr std::uintmax_t default_max_bytes = 16u << 20;
  static constexpr int default_files = 4;

  // Throws std::system_error when the file cannot be opened.
  explicit WireLogFile(std::filesystem::path path, std::uintmax_t max_bytes = default_max_bytes,
                       int files = default_files);
  ~WireLogFile();
  WireLogFile(const WireLogFile&) = delete;
  WireLogFile& operator=(const WireLogFile&) = delete;

  void write(const WireLogEntry& entry);

  const std::filesystem::path& path() const { return path_; }
  std::size_t write_errors() const;
  std::string last_error() const;

 private:
  void open_current();
  void rotate();

  const std::filesystem::path path_;
  const std::uintmax_t max_bytes_;
  const int files_;
  mutable std::mutex mutex_;
  int fd_ = -1;
  std::uintmax_t size_ = 0;
  std::size_t write_errors_ = 0;
  std::string last_error_;
};

}  // namespace calbench::instruments
