// The derived worker's threads (daemon/engine/derived_worker.*): the sweep calibrations run
// under SCHED_IDLE, so that their Monte Carlo only takes a core the engine and the
// instruments' replies leave free (bench_engine's last tenth against its first).
#include <gtest/gtest.h>
#include <sched.h>
#include <unistd.h>

#include <chrono>
#include <filesystem>
#include <fstream>
#include <sstream>
#include <thread>

#include "engine/derived_worker.hpp"
#include "engine/run_files.hpp"

namespace calbench::daemon {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

std::string first_line(const fs::path& p) {
  std::ifstream in(p);
  std::string line;
  std::getline(in, line);
  return line;
}

// The scheduling policy of this process's thread named `name` (proc(5): field 41 of stat),
// waiting (bounded) for the thread to start and set it; -1 when there is none.
int policy_of_thread(const std::string& name, int wanted) {
  int policy = -1;
  for (int k = 0; k < 200; ++k) {
    for (const auto& task : fs::directory_iterator("/proc/self/task")) {
      if (first_line(task.path() / "comm") != name) continue;
      const std::string stat = first_line(task.path() / "stat");
      std::istringstream rest(stat.substr(stat.rfind(')') + 2));  // from field 3, the state
      std::string field;
      for (int f = 3; f <= 41 && rest >> field; ++f)
        if (f == 41) policy = std::stoi(field);
    }
    if (policy == wanted) return policy;
    std::this_thread::sleep_for(10ms);
  }
  return policy;
}

TEST(DerivedWorker, TheCalibrationThreadRunsOnlyOnAnIdleCoreAndTheRowsThreadAsUsual) {
  const fs::path dir =
      fs::temp_directory_path() / ("calbench-derived-worker-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  {
    DerivedWorker worker(std::make_unique<ReadingsCsv>(dir / "readings.csv", ""),
                         calibration::CalibrationOptions{});
    EXPECT_EQ(policy_of_thread("calbench-calib", SCHED_IDLE), SCHED_IDLE);
    EXPECT_EQ(policy_of_thread("calbench-csv", SCHED_OTHER), SCHED_OTHER);
    EXPECT_TRUE(worker.drain().empty());
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace calbench::daemon
