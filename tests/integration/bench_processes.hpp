// A simulated bench and a daemon for the end-to-end tests: calbench-sim and calbenchd started
// on ephemeral loopback ports in a private directory, stopped by their process ids.
#pragma once

#include <atomic>
#include <chrono>
#include <cstdlib>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <thread>
#include <vector>

#include "child_process.hpp"
#include "http_client.hpp"

namespace calbench::testing {

namespace fs = std::filesystem;

const fs::path source_dir = CALBENCH_SOURCE_DIR;
// CALBENCH_BIN_DIR in the environment runs other builds of the executables (bench_engine
// against an older calbenchd, for the before-and-after figures).
inline const fs::path bin_dir = std::getenv("CALBENCH_BIN_DIR")
                                    ? fs::path(std::getenv("CALBENCH_BIN_DIR"))
                                    : fs::path(CALBENCH_BIN_DIR);

std::string slurp(const fs::path& p);
nlohmann::json read_json(const fs::path& p);

// The disk's fdatasync latency, as the benchmarks print it beside their figures: one append of
// a readings row and its fdatasync (what the journal does per reading) every `every`, in a file
// of its own under `dir`, on a thread of its own from construction to stop(), so that the
// figure is the disk's during the run.
struct SyncLatency {
  double median_ms = 0, p90_ms = 0;
};
class SyncProbe {
 public:
  explicit SyncProbe(const fs::path& dir,
                     std::chrono::milliseconds every = std::chrono::milliseconds(20));
  ~SyncProbe();
  SyncLatency stop();

 private:
  fs::path file_;
  std::atomic<bool> stopping_{false};
  std::vector<double> ms_;
  std::thread thread_;
};

// This machine's cost of waking up, as bench_campaign prints it beside its figures: a loopback
// TCP round trip (a few bytes each way, TCP_NODELAY) to a thread of this process after
// `silence` without traffic, which is what each exchange with a quiet instrument costs the
// simulated bench before any work of the daemon's; and how late a plain sleep of `silence` ends
// (timer slack 1 ns, as the engine's thread). Measured after the run, `rounds` times (about
// 2 x rounds x silence). Zeros when the loopback cannot be had.
struct WakeLatency {
  SyncLatency round_trip;  // median and p90, ms
  SyncLatency sleep_late;
};
WakeLatency measure_wake_latency(int rounds = 40,
                                 std::chrono::milliseconds silence = std::chrono::milliseconds(50));

class BenchProcesses {
 public:
  // bench: the simulated bench config (config/sim-bench.json if empty); time_scale for the sim.
  BenchProcesses(const std::string& name, double time_scale, nlohmann::json bench = nullptr);
  ~BenchProcesses();

  // A calbenchd on the same data directory, with `extra` flags (its log appends to daemon.log).
  void start_daemon(const std::vector<std::string>& extra = {});
  pid_t daemon_pid() const { return daemon_ ? daemon_->pid() : -1; }
  pid_t simulator_pid() const { return sim_ ? sim_->pid() : -1; }
  void kill_daemon();  // SIGKILL: the crash test
  int stop_daemon();   // SIGTERM and wait: the wait status
  // SIGKILL of calbench-sim, and a new one on the same ports (from its ready file): the bench
  // losing power and coming back (the stages unhomed).
  void kill_simulator();
  void restart_simulator();
  cli::ApiClient api() const;
  std::string token() const;
  const fs::path& dir() const { return dir_; }
  fs::path data_dir() const { return dir_ / "data"; }
  fs::path run_dir(const std::string& id) const { return data_dir() / "runs" / id; }
  std::string url() const { return url_; }
  // One line of JSON to the simulator's control endpoint, its one-line reply.
  nlohmann::json control(const nlohmann::json& request) const;

  // Submits a sequence file; returns the run id (fails the test on anything but 201).
  std::string submit(const fs::path& sequence) const;
  // Follows the event stream until the run ends; returns its final state.
  std::string wait_for_end(const std::string& id) const;

 private:
  fs::path dir_;
  std::unique_ptr<cli::ChildProcess> sim_;
  std::unique_ptr<cli::ChildProcess> daemon_;
  std::string url_;
  std::string time_scale_;
  std::string control_host_;
  int control_port_ = 0;
};

}  // namespace calbench::testing
