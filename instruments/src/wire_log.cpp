#include "calbench/instruments/wire_log.hpp"

#include <cstdio>
#include <ctime>

namespace calbench::instruments {

std::string format(const WireLogEntry& e) {
  const auto since_epoch = e.time.time_since_epoch();
  const auto secs = std::chrono::floor<std::chrono::seconds>(since_epoch);
  const auto micros = std::chrono::duration_cast<std::chrono::microseconds>(since_epoch - secs);
  const std::time_t t = secs.count();
  std::tm tm{};
  gmtime_r(&t, &tm);
  char stamp[80];
  std::snprintf(stamp, sizeof stamp, "%04d-%02d-%02dT%02d:%02d:%02d.%06ldZ", tm.tm_year + 1900,
                tm.tm_mon + 1, tm.tm_mday, tm.tm_hour, tm.tm_min, tm.tm_sec,
                static_cast<long>(micros.count()));
  std::string out =
      std::string(stamp) + " " + e.instrument + " " + static_cast<char>(e.direction) + " ";
  for (const char c : e.text) {
    const auto u = static_cast<unsigned char>(c);
    if (u < 0x20 || u == 0x7F || c == '\\') {
      char esc[8];
      std::snprintf(esc, sizeof esc, "\\x%02X", u);
      out += esc;
    } else {
      out += c;
    }
  }
  return out;
}

WireLog::WireLog(std::size_t capacity) : capacity_(capacity) {}

void WireLog::set_sink(Sink sink) {
  const std::lock_guard lock(mutex_);
  sink_ = std::move(sink);
}

void WireLog::record(std::string_view instrument, WireDirection direction, std::string_view text) {
  WireLogEntry entry{std::chrono::system_clock::now(), std::string(instrument), direction,
                     std::string(text)};
  const std::lock_guard lock(mutex_);
  if (sink_) sink_(entry);
  if (capacity_ == 0) {
    ++dropped_;
    return;
  }
  if (entries_.size() >= capacity_) {
    entries_.erase(entries_.begin());
    ++dropped_;
  }
  entries_.push_back(std::move(entry));
}

std::vector<WireLogEntry> WireLog::entries() const {
  const std::lock_guard lock(mutex_);
  return entries_;
}

std::vector<WireLogEntry> WireLog::take() {
  const std::lock_guard lock(mutex_);
  return std::exchange(entries_, {});
}

std::size_t WireLog::dropped() const {
  const std::lock_guard lock(mutex_);
  return dropped_;
}

}  // namespace calbench::instruments
