// The engine's overhead per position at --time-scale 0: with motion and integration instant,
// what is left between two journaled positions is calbenchd's own work (plan step, Modbus and
// SCPI round trips on loopback, journal fdatasync, readings.csv rewrite, events).
#include <algorithm>
#include <cstdio>
#include <sstream>

#include "bench_processes.hpp"

int main() {
  using namespace calbench::testing;
  BenchProcesses bench("bench-engine", 0.0);
  const std::string id = bench.submit(source_dir / "sequences" / "paper-3axis.json");
  const std::string state = bench.wait_for_end(id);
  std::vector<double> times_s;
  std::istringstream in(slurp(bench.run_dir(id) / "journal.jsonl"));
  for (std::string line; std::getline(in, line);) {
    const auto r = nlohmann::json::parse(line);
    if (r["type"] == "reading") times_s.push_back(r["time_s"].get<double>());
  }
  std::vector<double> per_position_ms;
  for (std::size_t i = 1; i < times_s.size(); ++i)
    per_position_ms.push_back(1e3 * (times_s[i] - times_s[i - 1]));
  std::sort(per_position_ms.begin(), per_position_ms.end());
  if (per_position_ms.empty()) {
    std::printf("run %s ended %s with no positions\n", id.c_str(), state.c_str());
    return 1;
  }
  const auto at = [&](double q) {
    return per_position_ms[std::size_t(q * double(per_position_ms.size() - 1))];
  };
  std::printf("engine overhead per position at --time-scale 0 (%zu positions, run %s):\n",
              times_s.size(), state.c_str());
  std::printf("  median %.2f ms   p99 %.2f ms   max %.2f ms\n", at(0.5), at(0.99),
              per_position_ms.back());
  return state == "completed" ? 0 : 1;
}
