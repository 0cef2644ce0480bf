// Starting calbench-sim and calbenchd for `calbench replay`, and waiting for their ready files.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <filesystem>
#include <string>
#include <vector>

namespace calbench::cli {

class ChildProcess {
 public:
  // Starts program with args; its stderr goes to log_file. Throws std::runtime_error.
  ChildProcess(const std::filesystem::path& program, const std::vector<std::string>& args,
               const std::filesystem::path& log_file);
  ~ChildProcess();  // SIGTERM, then waits (SIGKILL after 10 s)
  ChildProcess(const ChildProcess&) = delete;
  ChildProcess& operator=(const ChildProcess&) = delete;

  pid_t pid() const { return pid_; }
  bool running();
  int stop();  // SIGTERM and wait: the exit status

 private:
  pid_t pid_ = -1;
  int status_ = 0;
};

// Waits (inotify, no polling) until `file` exists, or the child dies, or the timeout passes.
bool wait_for_file(const std::filesystem::path& file, ChildProcess& writer,
                   std::chrono::milliseconds timeout);

// The directory of the running executable: calbench-sim and calbenchd sit beside calbench.
std::filesystem::path own_directory();

}  // namespace calbench::cli
