// The record store under a lab's load, for each backend (SQLite in a temporary directory, and a
// private PostgreSQL 15 with fsync on): 10,000 recorded calibrations (one DUT with 1,000 of
// them, 900 DUTs with 10 each), each with 36 calibrated values and 3 pieces of equipment.
// Printed per backend: the load (in transactions of 500 runs), runs_of of the DUT with 1,000
// calibrations, its headlines_of (the tumble model's bias and scale factor, what a history reads)
// and duts() of the 901 DUTs (median and p90 of 20 calls each), record_run of a
// new run (one transaction, committed to the disk: median and p90 of 200) and of a replay
// (unchanged, nothing written), issue_certificate; beside them the disk's fdatasync latency
// (median, p90) sampled every 20 ms in the store's directory during the same calls.
//   bench_store            (no arguments; docs/performance.md has the figures)
#include <fcntl.h>
#include <unistd.h>

#include <time.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <filesystem>
#include <functional>
#include <thread>

#include "connections.hpp"
#include "postgres_cluster.hpp"
#include "sql_record_store.hpp"

namespace {

namespace fs = std::filesystem;
using calbench::store::CalibratedValue;
using calbench::store::Dut;
using calbench::store::SqlRecordStore;
using calbench::store::StoredRun;
using Clock = std::chrono::steady_clock;

constexpr int kHeavyRuns = 1000;
constexpr int kOtherDuts = 900;
constexpr int kRunsPerOtherDut = 10;
constexpr int kLoadBatch = 500;
constexpr int kRepeats = 20;
constexpr int kRecordRepeats = 200;

struct Spread {
  double median_ms = 0, p90_ms = 0;
  double cpu_median_ms = 0;  // this process's CPU time per call (the rest is waiting)
};

double process_cpu_ms() {
  timespec now{};
  ::clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &now);
  return static_cast<double>(now.tv_sec) * 1e3 + static_cast<double>(now.tv_nsec) / 1e6;
}

Spread spread_of(std::vector<double> ms) {
  if (ms.empty()) return {};
  std::sort(ms.begin(), ms.end());
  return {ms[ms.size() / 2], ms[static_cast<std::size_t>(0.9 * static_cast<double>(ms.size()))]};
}

double elapsed_ms(Clock::time_point since) {
  return std::chrono::duration<double, std::milli>(Clock::now() - since).count();
}

Spread timed(int repeats, const std::function<void(int)>& call) {
  std::vector<double> ms, cpu_ms;
  for (int i = 0; i < repeats; ++i) {
    const auto start = Clock::now();
    const double cpu_start = process_cpu_ms();
    call(i);
    ms.push_back(elapsed_ms(start));
    cpu_ms.push_back(process_cpu_ms() - cpu_start);
  }
  Spread spread = spread_of(ms);
  spread.cpu_median_ms = spread_of(cpu_ms).median_ms;
  return spread;
}

// fdatasync of a small append every 20 ms in `directory`, on its own thread, until stop().
class SyncSampler {
 public:
  explicit SyncSampler(const fs::path& directory) : file_(directory / "fdatasync-sample") {
    thread_ = std::thread([this] {
      const int fd = ::open(file_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
      if (fd < 0) return;
      while (!stopping_) {
        if (::write(fd, "0123456789abcdef\n", 17) != 17) break;
        const auto start = Clock::now();
        if (::fdatasync(fd) != 0) break;
        ms_.push_back(elapsed_ms(start));
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
      ::close(fd);
    });
  }
  Spread stop() {
    stopping_ = true;
    if (thread_.joinable()) thread_.join();
    std::error_code ignored;
    fs::remove(file_, ignored);
    return spread_of(ms_);
  }
  ~SyncSampler() { stop(); }

 private:
  fs::path file_;
  std::atomic<bool> stopping_{false};
  std::vector<double> ms_;
  std::thread thread_;
};

StoredRun calibration(const std::string& bench_id, int number, const std::string& dut_serial) {
  StoredRun run;
  run.bench_id = bench_id;
  run.run_id = "run-" + std::to_string(number);
  run.dut_serial = dut_serial;
  run.state = "completed";
  run.sequence_name = "paper";
  char ended[32];
  std::snprintf(ended, sizeof ended, "20%02d-%02d-%02dT%02d:%02d:00Z", 20 + number % 7,
                1 + number % 12, 1 + number % 28, number % 24, number % 60);
  run.started_utc = ended;
  run.ended_utc = ended;
  run.equipment = {{"dmm-x", "A-0001", "HEWLETT-PACKARD,34401A,0,11-5-2", "2030-01-01", false},
                   {"dmm-y", "A-0002", "HEWLETT-PACKARD,34401A,0,11-5-2", "2030-01-01", false},
                   {"sweep", "A-0003", "", "2030-01-01", false}};
  for (const char* model : {"paper", "tumble", "matrix", "norm"}) {
    for (const char* axis : {"X", "Y", "Z"}) {
      for (const char* quantity : {"bias_v", "scale_factor_v_per_g", "misalignment_rad"}) {
        const double value = 0.001 * number + (axis[0] - 'X');
        run.values.push_back(CalibratedValue{model, axis, quantity, value, 1e-5, 2e-5, 2.0});
      }
    }
  }
  run.conditions = {{"temperature_c", {{"min", 21.5}, {"max", 22.0}}}};
  run.calibration_sha256 = std::string(64, 'c');
  return run;
}

void measure(const std::string& name, const std::string& location, const fs::path& directory) {
  SqlRecordStore store(calbench::store::open_sql_connection(location));
  store.add_dut(Dut{"SN-HEAVY", "Analog Devices", "ADXL355", "lab", "", "", ""});
  for (int d = 0; d < kOtherDuts; ++d) {
    store.add_dut(
        Dut{"SN-" + std::to_string(10000 + d), "Analog Devices", "ADXL355", "lab", "", "", ""});
  }
  std::vector<StoredRun> batch;
  int number = 0;
  const auto load_start = Clock::now();
  const auto flush = [&] {
    store.record_runs(batch);
    batch.clear();
  };
  for (int i = 0; i < kHeavyRuns; ++i) {
    batch.push_back(calibration("bench-a", number++, "SN-HEAVY"));
    if (batch.size() == kLoadBatch) flush();
  }
  for (int d = 0; d < kOtherDuts; ++d) {
    for (int i = 0; i < kRunsPerOtherDut; ++i) {
      batch.push_back(calibration("bench-" + std::to_string(d % 4), number++,
                                  "SN-" + std::to_string(10000 + d)));
      if (batch.size() == kLoadBatch) flush();
    }
  }
  if (!batch.empty()) flush();
  const double load_s = elapsed_ms(load_start) / 1000;

  SyncSampler sampler(directory);
  std::size_t history_size = 0;
  const Spread history =
      timed(kRepeats, [&](int) { history_size = store.runs_of("SN-HEAVY").size(); });
  std::size_t headline_count = 0;
  const std::vector<calbench::store::ValueName> wanted = {{"tumble", "bias_v"},
                                                          {"tumble", "scale_factor_v_per_g"}};
  const Spread headlines = timed(kRepeats, [&](int) {
    headline_count = 0;
    for (const auto& run : store.headlines_of("SN-HEAVY", wanted))
      headline_count += run.values.size();
  });
  std::size_t dut_count = 0;
  const Spread listing = timed(kRepeats, [&](int) { dut_count = store.duts().size(); });
  const Spread recording = timed(kRecordRepeats, [&](int i) {
    store.record_run(calibration("bench-new", 100000 + i, "SN-HEAVY"));
  });
  const Spread replaying = timed(kRecordRepeats, [&](int i) {
    store.record_run(calibration("bench-new", 100000 + i, "SN-HEAVY"));
  });
  const Spread issuing = timed(50, [&](int i) {
    store.issue_certificate("bench-new", "run-" + std::to_string(100000 + i), "bench");
  });
  const Spread sync = sampler.stop();

  std::printf("== %s (%s)\n", name.c_str(), store.location().c_str());
  std::printf("  load: %d runs x %zu values in %.1f s (transactions of %d runs)\n", number,
              calibration("b", 0, "").values.size(), load_s, kLoadBatch);
  std::printf("  runs_of(DUT with %zu runs): median %.2f ms, p90 %.2f ms (CPU %.2f ms)\n",
              history_size, history.median_ms, history.p90_ms, history.cpu_median_ms);
  std::printf(
      "  headlines_of(DUT, tumble bias and scale factor: %zu values): median %.2f ms, p90 %.2f ms "
      "(CPU %.2f ms)\n",
      headline_count, headlines.median_ms, headlines.p90_ms, headlines.cpu_median_ms);
  std::printf("  duts() of %zu: median %.2f ms, p90 %.2f ms (CPU %.2f ms)\n", dut_count,
              listing.median_ms, listing.p90_ms, listing.cpu_median_ms);
  std::printf("  record_run (new): median %.2f ms, p90 %.2f ms\n", recording.median_ms,
              recording.p90_ms);
  std::printf("  record_run (replay, unchanged): median %.2f ms, p90 %.2f ms\n",
              replaying.median_ms, replaying.p90_ms);
  std::printf("  issue_certificate: median %.2f ms, p90 %.2f ms\n", issuing.median_ms,
              issuing.p90_ms);
  std::printf("  fdatasync in %s meanwhile: median %.2f ms, p90 %.2f ms\n",
              directory.string().c_str(), sync.median_ms, sync.p90_ms);
}

}  // namespace

int main() {
  try {
    std::string pattern = (fs::temp_directory_path() / "calbench-bench-store-XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    const fs::path directory = pattern;
    measure("SQLite", "sqlite:" + (directory / "records.sqlite").string(), directory);
    fs::remove_all(directory);

    calbench::test_support::PostgresCluster cluster({.durable = true});
    cluster.start();
    measure("PostgreSQL 15", "postgresql:" + cluster.create_database("bench_store"),
            cluster.directory());
  } catch (const std::exception& error) {
    std::fprintf(stderr, "bench_store: %s\n", error.what());
    return 1;
  }
  return 0;
}
