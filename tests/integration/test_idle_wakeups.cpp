// An idle daemon sleeps: every wait of calbenchd and calbench-sim is woken by its event (a
// condition variable, a stop token, an Asio timer at its deadline), never by a polling slice.
// Counted as the kernel counts it: the voluntary context switches of every thread of the
// process (/proc/PID/task/*/status), each one a sleep that ended.
#include <gtest/gtest.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <string>
#include <thread>

#include "bench_processes.hpp"
#include "test_time.hpp"

namespace calbench::testing {
namespace {

using namespace std::chrono_literals;

// The sum over the process's threads of voluntary_ctxt_switches.
long voluntary_switches(pid_t pid) {
  long total = 0;
  const fs::path tasks = fs::path("/proc") / std::to_string(pid) / "task";
  for (const auto& task : fs::directory_iterator(tasks)) {
    std::ifstream status(task.path() / "status");
    std::string line;
    while (std::getline(status, line))
      if (line.rfind("voluntary_ctxt_switches:", 0) == 0)
        total += std::stol(line.substr(line.find(':') + 1));
  }
  return total;
}

struct Wakeups {
  long daemon = 0;
  long simulator = 0;
};

Wakeups wakeups_over(const BenchProcesses& bench, std::chrono::milliseconds window) {
  const long daemon_before = voluntary_switches(bench.daemon_pid());
  const long sim_before = voluntary_switches(bench.simulator_pid());
  std::this_thread::sleep_for(window);
  return {voluntary_switches(bench.daemon_pid()) - daemon_before,
          voluntary_switches(bench.simulator_pid()) - sim_before};
}

// What a daemon does after its start or a run (the first probe; a run's files, its record in
// the store, the sweep calibrator's end) is done off the thread that reported it and, on a loaded
// machine, may take longer than a moment: the window starts once calbenchd has slept through
// half a second, or after 10 s (scaled) all the same. A periodic wake-up of half a second or
// less never lets it, and the window then counts it.
void wait_until_calbenchd_sleeps(const BenchProcesses& bench) {
  const auto deadline = std::chrono::steady_clock::now() + test_support::within(10s);
  while (std::chrono::steady_clock::now() < deadline && wakeups_over(bench, 500ms).daemon > 0) {
  }
}

// A polling slice of 1 s in any thread is 3 wake-ups in the window; the bound leaves room for
// one stray wake-up of each process (a late log flush), not for a periodic one.
constexpr auto window = 3s;
constexpr long at_most = 1;

TEST(IdleDaemon, NeitherCalbenchdNorTheSimulatorWakesWhenNothingHappens) {
  BenchProcesses bench("idle-wakeups", 0.0);
  wait_until_calbenchd_sleeps(bench);  // the start-up's work (the first probe) is over
  const Wakeups idle = wakeups_over(bench, window);
  EXPECT_LE(idle.daemon, at_most) << "calbenchd woke " << idle.daemon << " times in 3 s";
  EXPECT_LE(idle.simulator, at_most) << "calbench-sim woke " << idle.simulator << " times in 3 s";
}

TEST(IdleDaemon, SleepsAgainAfterARunAndADashboardSession) {
  BenchProcesses bench("idle-after-run", 0.0);
  const std::string id = bench.submit(source_dir / "sequences" / "paper-3axis.json");
  ASSERT_EQ(bench.wait_for_end(id), "completed");
  // A dashboard session: its expiry is a deadline hours away, not a periodic sweep.
  const auto session = bench.api().post("/api/v1/session", "");
  ASSERT_EQ(session.status, 201) << session.body;
  wait_until_calbenchd_sleeps(bench);  // the run's threads have ended, its files are written
  const Wakeups idle = wakeups_over(bench, window);
  EXPECT_LE(idle.daemon, at_most) << "calbenchd woke " << idle.daemon << " times in 3 s";
  EXPECT_LE(idle.simulator, at_most) << "calbench-sim woke " << idle.simulator << " times in 3 s";
}

}  // namespace
}  // namespace calbench::testing
