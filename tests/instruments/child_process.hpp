// Runs a peer program for a test (e.g. /usr/bin/python3 with a pymodbus script), reads lines
// from its stdout with a deadline, and stops it by its pid (SIGTERM, then SIGKILL).
#pragma once

#include <sys/types.h>

#include <chrono>
#include <optional>
#include <string>
#include <vector>

namespace calbench::test {

class ChildProcess {
 public:
  explicit ChildProcess(std::vector<std::string> argv);
  ~ChildProcess();
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  // The next stdout line, or nullopt when none came in time or the child closed stdout.
  std::optional<std::string> read_line(std::chrono::milliseconds timeout);
  pid_t pid() const { return pid_; }
  int stop();  // exit status as waitpid reports it

 private:
  pid_t pid_ = -1;
  int out_fd_ = -1;
  std::string buffer_;
  std::optional<int> status_;
};

}  // namespace calbench::test
