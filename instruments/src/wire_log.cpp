#include "calbench/instruments/wire_log.hpp"

#include <fcntl.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstdio>
#include <cstring>
#include <ctime>
#include <system_error>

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
  if (ring_.size() < capacity_) {
    ring_.push_back(std::move(entry));
    return;
  }
  ring_[next_] = std::move(entry);
  next_ = (next_ + 1) % capacity_;
  ++dropped_;
}

std::vector<WireLogEntry> WireLog::ordered() const {
  std::vector<WireLogEntry> out;
  out.reserve(ring_.size());
  for (std::size_t k = 0; k < ring_.size(); ++k) out.push_back(ring_[(next_ + k) % ring_.size()]);
  return out;
}

std::vector<WireLogEntry> WireLog::entries() const {
  const std::lock_guard lock(mutex_);
  return ordered();
}

std::vector<WireLogEntry> WireLog::take() {
  const std::lock_guard lock(mutex_);
  std::vector<WireLogEntry> out = ordered();
  ring_.clear();
  next_ = 0;
  return out;
}

std::size_t WireLog::dropped() const {
  const std::lock_guard lock(mutex_);
  return dropped_;
}

namespace {

std::filesystem::path numbered(const std::filesystem::path& path, int k) {
  return k == 0 ? path : std::filesystem::path(path.string() + "." + std::to_string(k));
}

}  // namespace

WireLogFile::WireLogFile(std::filesystem::path path, std::uintmax_t max_bytes, int files)
    : path_(std::move(path)), max_bytes_(max_bytes), files_(files < 1 ? 1 : files) {
  open_current();
  if (fd_ < 0)
    throw std::system_error(errno, std::generic_category(),
                            path_.string() + ": cannot open the wire log");
}

WireLogFile::~WireLogFile() {
  if (fd_ >= 0) ::close(fd_);
}

void WireLogFile::open_current() {
  fd_ = ::open(path_.c_str(), O_WRONLY | O_CREAT | O_APPEND | O_CLOEXEC, 0640);
  if (fd_ < 0) return;
  struct stat st {};
  size_ = ::fstat(fd_, &st) == 0 ? std::uintmax_t(st.st_size) : 0;
}

void WireLogFile::rotate() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
  std::error_code ignored;
  std::filesystem::remove(numbered(path_, files_ - 1), ignored);
  for (int k = files_ - 2; k >= 0; --k) {
    std::error_code missing;  // a gap in the numbers (files deleted by hand) is no error
    std::filesystem::rename(numbered(path_, k), numbered(path_, k + 1), missing);
  }
  if (files_ == 1) std::filesystem::remove(path_, ignored);
  open_current();
}

void WireLogFile::write(const WireLogEntry& entry) {
  const std::string line = format(entry) + "\n";
  const std::lock_guard lock(mutex_);
  if (fd_ >= 0 && size_ > 0 && size_ + line.size() > max_bytes_) rotate();
  if (fd_ < 0) open_current();  // after a failed open or rotation: try again now
  if (fd_ < 0) {
    ++write_errors_;
    last_error_ = path_.string() + ": cannot open the wire log: " + std::strerror(errno);
    return;
  }
  std::size_t written = 0;
  while (written < line.size()) {
    const ssize_t n = ::write(fd_, line.data() + written, line.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      ++write_errors_;
      last_error_ = path_.string() + ": cannot write the wire log: " + std::strerror(errno);
      break;
    }
    written += std::size_t(n);
  }
  size_ += written;
}

std::size_t WireLogFile::write_errors() const {
  const std::lock_guard lock(mutex_);
  return write_errors_;
}

std::string WireLogFile::last_error() const {
  const std::lock_guard lock(mutex_);
  return last_error_;
}

}  // namespace calbench::instruments
