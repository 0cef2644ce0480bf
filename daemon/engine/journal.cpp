#include "calbench/jsonio/parse.hpp"
#include "journal.hpp"

#include <fcntl.h>
#include <linux/falloc.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <fstream>
#include <system_error>

namespace calbench::daemon {

namespace {

[[noreturn]] void fail(const std::string& what, const std::filesystem::path& path) {
  throw std::system_error(errno, std::generic_category(), what + " " + path.string());
}

}  // namespace

Journal::Journal(std::filesystem::path path) : path_(std::move(path)) {
  fd_ = ::open(path_.c_str(), O_RDWR | O_CREAT | O_CLOEXEC, 0644);
  if (fd_ < 0) fail("cannot open the journal", path_);
  const off_t size = ::lseek(fd_, 0, SEEK_END);
  if (size > 0) {
    // Find the end of the last complete line and cut what follows it.
    off_t keep = size;
    char c = 0;
    while (keep > 0) {
      if (::pread(fd_, &c, 1, keep - 1) != 1) fail("cannot read the journal", path_);
      if (c == '\n') break;
      --keep;
    }
    if (keep != size) {
      if (::ftruncate(fd_, keep) != 0) fail("cannot cut the torn line of the journal", path_);
      ::fdatasync(fd_);
    }
  }
  size_ = ::lseek(fd_, 0, SEEK_END);
  reserve();
}

// Blocks kept beyond the end (the file's size unchanged), so that the end record still fits
// when the disk fills up with something else. Where the file system cannot, nothing is lost.
void Journal::reserve() {
  constexpr off_t chunk = 64 * 1024;
  if (size_ + chunk / 2 <= reserved_to_) return;
  if (::fallocate(fd_, FALLOC_FL_KEEP_SIZE, size_, chunk) == 0) reserved_to_ = size_ + chunk;
}

Journal::~Journal() {
  if (fd_ >= 0) ::close(fd_);
}

void Journal::append(const nlohmann::json& record) {
  // An instrument's garbled reply may reach an error text: never let it cost the record.
  const std::string line =
      record.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace) + "\n";
  std::size_t written = 0;
  while (written < line.size()) {
    const ssize_t n = ::write(fd_, line.data() + written, line.size() - written);
    if (n < 0) {
      if (errno == EINTR) continue;
      cut_back("cannot write the journal");
    }
    written += std::size_t(n);
  }
  if (::fdatasync(fd_) != 0) cut_back("cannot sync the journal");
  size_ += off_t(line.size());
  reserve();
}

// A record that did not make it is cut off whole: the journal ends with its last complete
// record, and the next append (the end record) starts a line of its own.
void Journal::cut_back(const std::string& what) {
  const int error = errno;
  if (::ftruncate(fd_, size_) == 0) ::fdatasync(fd_);
  ::lseek(fd_, size_, SEEK_SET);
  errno = error;
  fail(what, path_);
}

JournalContents read_journal(const std::filesystem::path& path) {
  JournalContents contents;
  std::ifstream in(path, std::ios::binary);
  if (!in) return contents;
  std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  std::size_t start = 0, line_number = 0;
  while (start < text.size()) {
    const std::size_t end = text.find('\n', start);
    ++line_number;
    if (end == std::string::npos) {  // no newline: the writer died in the middle of it
      contents.torn_tail = true;
      break;
    }
    const std::string line = text.substr(start, end - start);
    start = end + 1;
    if (line.empty()) continue;
    try {
      contents.records.push_back(jsonio::parse(line));
    } catch (const nlohmann::json::parse_error& e) {
      if (start >= text.size()) {
        contents.torn_tail = true;
        break;
      }
      throw std::runtime_error(path.string() + ":" + std::to_string(line_number) +
                               ": not a JSON record: " + e.what());
    }
  }
  return contents;
}

}  // namespace calbench::daemon
