// The engine's overhead per position at --time-scale 0: with motion and integration instant,
// what is left between two journaled positions is calbenchd's own work (plan step, Modbus and
// SCPI round trips on loopback, journal fdatasync, readings.csv row, events) and the
// simulator's replies. Printed for the paper sequence (108 positions) and for the same three
// sweeps at a third of a degree (3240 positions): median and p99, the first tenth's median
// against the last tenth's (a cost that grows with the run shows there), the daemon's CPU per
// position, and the daemon's peak RSS (each run in a daemon of its own). Before the runs, the
// heap the run's plan holds for as long as the run (make_plan in this process, mallinfo2).
// Beside each run: the disk's fdatasync latency (median, p90) sampled every 20 ms during it in
// the daemon's data directory (SyncProbe), and GET /api/v1/runs/ID of the finished run read 100
// times (median, and the daemon's peak RSS that adds: the peak RSS column includes it).
//   bench_engine [--positions 108,3240] [--repeat N]
// CALBENCH_BENCH_KEEP=DIR copies each run's directory there (DIR/run-3240, ...), with the
// daemon's wire.log and daemon.log.
// CALBENCH_BIN_DIR=DIR runs the calbenchd and calbench-sim of another build (before/after).
#include <malloc.h>
#include <unistd.h>

#include <algorithm>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <fstream>
#include <sstream>
#include <string>
#include <vector>

#include "bench_processes.hpp"
#include "calbench/instruments/bench_config.hpp"
#include "calbench/sequences/sequence.hpp"
#include "engine/plan.hpp"

namespace {

using namespace calbench::testing;
using nlohmann::json;

struct ProcessUsage {
  double cpu_s = 0;        // user + system
  double peak_rss_kb = 0;  // VmHWM
};

ProcessUsage usage_of(pid_t pid) {
  ProcessUsage u;
  std::ifstream stat("/proc/" + std::to_string(pid) + "/stat");
  std::string text((std::istreambuf_iterator<char>(stat)), std::istreambuf_iterator<char>());
  // Fields after the command (which may hold spaces) start after the last ')'.
  std::istringstream rest(text.substr(text.rfind(')') + 2));
  std::vector<std::string> f;
  for (std::string x; rest >> x;) f.push_back(x);
  if (f.size() > 13)
    u.cpu_s = (std::stod(f[11]) + std::stod(f[12])) / double(::sysconf(_SC_CLK_TCK));
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(status, line);)
    if (line.rfind("VmHWM:", 0) == 0) u.peak_rss_kb = std::stod(line.substr(6));
  return u;
}

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::size_t(q * double(v.size() - 1) + 0.5)];
}

// paper-3axis.json with `count` positions per sweep (the step shrunk to cover the circle).
fs::path sequence_with(std::size_t per_sweep, const fs::path& dir) {
  json s = read_json(source_dir / "sequences" / "paper-3axis.json");
  for (json& step : s["steps"])
    if (step["type"] == "sweep") {
      step["count"] = per_sweep;
      step["step_deg"] = 360.0 / double(per_sweep);
    }
  s["name"] = "paper-3axis-" + std::to_string(3 * per_sweep);
  const fs::path file = dir / (s["name"].get<std::string>() + ".json");
  std::ofstream(file) << s.dump(2);
  return file;
}

// Bytes malloc has handed out: from the arenas, and mmapped (a block of 128 KB and more).
std::size_t heap_in_use() {
  const struct mallinfo2 m = ::mallinfo2();
  return m.uordblks + m.hblkhd;
}

// The heap bytes the plan of `positions` positions holds (what calbenchd keeps for the whole
// run): in use after make_plan less in use before, the plan alive (malloc's chunk headers in).
void print_plan_heap(std::size_t positions) {
  const fs::path dir =
      fs::temp_directory_path() / ("bench-engine-plan-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  const auto bench =
      calbench::instruments::load_bench_config(source_dir / "config" / "sim-bench.json");
  const auto sequence =
      calbench::sequences::load_sequence(sequence_with(positions / 3, dir), bench);
  fs::remove_all(dir);
  const std::size_t before = heap_in_use();
  const calbench::daemon::Plan plan = calbench::daemon::make_plan(sequence, bench);
  const std::size_t after = heap_in_use();
  std::printf("plan of %zu positions, %zu actions: %.1f KB on the heap (%.1f bytes per position)\n",
              plan.positions.size(), plan.actions.size(), double(after - before) / 1024.0,
              double(after - before) / double(plan.positions.size()));
}

struct Figures {
  std::size_t positions = 0;
  std::string state;
  double median_ms = 0, p99_ms = 0, max_ms = 0, first_tenth_ms = 0, last_tenth_ms = 0;
  double cpu_ms_per_position = 0, peak_rss_mb = 0, wall_s = 0;
  // GET /api/v1/runs/ID of the finished run, status_reads times (client to client, loopback):
  // the median, and the daemon's peak and resident memory after them less before them.
  double status_first_ms = 0, status_median_ms = 0, status_peak_rss_mb = 0, status_rss_mb = 0;
  SyncLatency sync;  // the disk's fdatasync, sampled beside the run's directory during it
};

constexpr int status_reads = 100;

double resident_kb(pid_t pid) {
  std::ifstream status("/proc/" + std::to_string(pid) + "/status");
  for (std::string line; std::getline(status, line);)
    if (line.rfind("VmRSS:", 0) == 0) return std::stod(line.substr(6));
  return 0;
}

// The finished run's status read status_reads times; its cost in time and in memory.
void measure_status_reads(const BenchProcesses& bench, const std::string& id, Figures& out) {
  const auto api = bench.api();
  const double peak_before_kb = usage_of(bench.daemon_pid()).peak_rss_kb;
  const double rss_before_kb = resident_kb(bench.daemon_pid());
  std::vector<double> ms;
  for (int k = 0; k < status_reads; ++k) {
    const auto t0 = std::chrono::steady_clock::now();
    const auto reply = api.get("/api/v1/runs/" + id);
    ms.push_back(
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count());
    if (reply.status != 200)
      std::fprintf(stderr, "status read: %d %s\n", reply.status, reply.body.c_str());
  }
  out.status_first_ms = ms.front();
  out.status_median_ms = quantile(ms, 0.5);
  out.status_peak_rss_mb = (usage_of(bench.daemon_pid()).peak_rss_kb - peak_before_kb) / 1024.0;
  out.status_rss_mb = (resident_kb(bench.daemon_pid()) - rss_before_kb) / 1024.0;
}

Figures run_once(std::size_t positions) {
  Figures out;
  BenchProcesses bench("bench-engine-" + std::to_string(positions), 0.0);
  const fs::path sequence = sequence_with(positions / 3, bench.dir());
  const ProcessUsage before = usage_of(bench.daemon_pid());
  const auto t0 = std::chrono::steady_clock::now();
  SyncProbe probe(bench.data_dir());
  const std::string id = bench.submit(sequence);
  out.state = bench.wait_for_end(id);
  out.wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  out.sync = probe.stop();
  const ProcessUsage at_end = usage_of(bench.daemon_pid());
  measure_status_reads(bench, id, out);
  // The peak with the status reads in: what someone looking at the finished run costs.
  ProcessUsage after = usage_of(bench.daemon_pid());
  after.cpu_s = at_end.cpu_s;
  std::vector<double> times_s;
  std::istringstream in(slurp(bench.run_dir(id) / "journal.jsonl"));
  for (std::string line; std::getline(in, line);) {
    // The figure does not depend on the records library: the line's own keys, read raw.
    const auto r = json::parse(line);
    if (r["type"] == "reading") times_s.push_back(r["time_s"].get<double>());
  }
  std::vector<double> per_position_ms;
  for (std::size_t i = 1; i < times_s.size(); ++i)
    per_position_ms.push_back(1e3 * (times_s[i] - times_s[i - 1]));
  out.positions = times_s.size();
  if (per_position_ms.empty()) return out;
  out.median_ms = quantile(per_position_ms, 0.5);
  out.p99_ms = quantile(per_position_ms, 0.99);
  out.max_ms = *std::max_element(per_position_ms.begin(), per_position_ms.end());
  const std::size_t tenth = std::max<std::size_t>(1, per_position_ms.size() / 10);
  out.first_tenth_ms =
      quantile({per_position_ms.begin(), per_position_ms.begin() + long(tenth)}, 0.5);
  out.last_tenth_ms = quantile({per_position_ms.end() - long(tenth), per_position_ms.end()}, 0.5);
  out.cpu_ms_per_position = 1e3 * (after.cpu_s - before.cpu_s) / double(out.positions);
  out.peak_rss_mb = after.peak_rss_kb / 1024.0;
  // CALBENCH_BENCH_KEEP=DIR keeps each run's files (calibration.json, journal) for a look.
  if (const char* keep = std::getenv("CALBENCH_BENCH_KEEP")) {
    const fs::path to = fs::path(keep) / ("run-" + std::to_string(out.positions));
    fs::remove_all(to);
    fs::create_directories(to.parent_path());
    fs::copy(bench.run_dir(id), to, fs::copy_options::recursive);
    // The daemon's wire log (one line per exchange, microsecond stamps: where a position's
    // time goes) and its own log.
    for (const fs::path& log : {bench.dir() / "data" / "wire.log", bench.dir() / "daemon.log"})
      if (fs::exists(log)) fs::copy_file(log, to / log.filename());
  }
  return out;
}

}  // namespace

int main(int argc, char** argv) {
  std::vector<std::size_t> sizes{108, 3240};
  int repeat = 1;
  for (int i = 1; i + 1 < argc; i += 2) {
    if (!std::strcmp(argv[i], "--positions")) {
      sizes.clear();
      std::istringstream list(argv[i + 1]);
      for (std::string n; std::getline(list, n, ',');) sizes.push_back(std::stoul(n));
    } else if (!std::strcmp(argv[i], "--repeat")) {
      repeat = std::max(1, std::atoi(argv[i + 1]));
    }
  }
  for (std::size_t n : sizes) print_plan_heap(n);
  std::printf("engine overhead per position at --time-scale 0 (calbenchd and calbench-sim of %s)\n",
              bin_dir.c_str());
  std::printf("%9s %10s %9s %9s %9s %12s %11s %9s %11s %8s %20s %22s\n", "positions", "state",
              "median", "p99", "max", "first 1/10", "last 1/10", "CPU/pos", "peak RSS", "wall",
              "fdatasync med/p90", "status read, +peak");
  bool ok = true;
  std::vector<Figures> all;
  for (int k = 0; k < repeat; ++k)
    for (std::size_t n : sizes) {
      const Figures f = run_once(n);
      all.push_back(f);
      ok = ok && f.state == "completed";
      std::printf(
          "%9zu %10s %6.2f ms %6.2f ms %6.1f ms %9.2f ms %8.2f ms %6.2f ms %8.1f MB %6.1f s"
          " %7.3f/%6.3f ms %8.3f ms, %+5.2f MB\n",
          f.positions, f.state.c_str(), f.median_ms, f.p99_ms, f.max_ms, f.first_tenth_ms,
          f.last_tenth_ms, f.cpu_ms_per_position, f.peak_rss_mb, f.wall_s, f.sync.median_ms,
          f.sync.p90_ms, f.status_median_ms, f.status_peak_rss_mb);
      std::fflush(stdout);
    }
  for (const Figures& f : all)
    if (f.positions >= 1000)
      std::printf("linearity over %zu positions: last tenth / first tenth = %.2f (target <= 1.2)\n",
                  f.positions, f.first_tenth_ms > 0 ? f.last_tenth_ms / f.first_tenth_ms : 0.0);
  for (const Figures& f : all) {
    std::printf(
        "%zu positions: median %.2f ms - fdatasync median %.3f ms = %.2f ms (target <= 0.5 ms)\n",
        f.positions, f.median_ms, f.sync.median_ms, f.median_ms - f.sync.median_ms);
    std::printf(
        "%zu positions: GET /api/v1/runs/ID of the finished run: first %.3f ms, median of %d "
        "%.3f ms (target < 1 ms); peak RSS %+.2f MB, RSS %+.2f MB after them\n",
        f.positions, f.status_first_ms, status_reads, f.status_median_ms, f.status_peak_rss_mb,
        f.status_rss_mb);
  }
  // The largest plan's peak less the smallest's: with --repeat, the medians of each size's runs
  // (a daemon's peak moves by a megabyte from run to run with what its threads hold at once).
  if (sizes.size() >= 2) {
    const auto median_peak_mb = [&](std::size_t positions) {
      std::vector<double> peaks;
      for (const Figures& f : all)
        if (f.positions == positions) peaks.push_back(f.peak_rss_mb);
      return quantile(std::move(peaks), 0.5);
    };
    const auto [smallest, largest] = std::minmax_element(sizes.begin(), sizes.end());
    std::printf(
        "peak RSS %zu positions - %zu positions, status reads included: %+.1f MB (target "
        "within 2 MB)%s\n",
        *largest, *smallest, median_peak_mb(*largest) - median_peak_mb(*smallest),
        repeat > 1 ? (" (medians of " + std::to_string(repeat) + " runs each)").c_str() : "");
  }
  return ok ? 0 : 1;
}
