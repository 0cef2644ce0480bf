// The run journal: append-only JSON Lines, each record made durable (fdatasync) before the
// engine moves on, so that kill -9 loses at most the position being measured.
#pragma once

#include <sys/types.h>

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace calbench::daemon {

class Journal {
 public:
  // Opens for appending, creating the file; a torn last line (no newline: the process died
  // mid-write) is cut off first so that the next record starts on a line of its own.
  explicit Journal(std::filesystem::path path);
  ~Journal();
  Journal(const Journal&) = delete;
  Journal& operator=(const Journal&) = delete;

  // Appends one record and waits until it is on the disk. Throws std::system_error, after
  // cutting off whatever part of the record was written.
  void append(const nlohmann::json& record);
  const std::filesystem::path& path() const { return path_; }

 private:
  void reserve();
  [[noreturn]] void cut_back(const std::string& what);

  std::filesystem::path path_;
  int fd_ = -1;
  off_t size_ = 0;         // the end of the last complete record
  off_t reserved_to_ = 0;  // allocated (not yet written) up to here
};

struct JournalContents {
  std::vector<nlohmann::json> records;
  bool torn_tail = false;  // the last line was incomplete and was dropped
};

// Reads every complete record; a torn or unparsable last line is dropped (and reported), an
// unparsable line elsewhere is an error naming the line.
JournalContents read_journal(const std::filesystem::path& path);

}  // namespace calbench::daemon
