// Helpers of the fault-matrix, restart and constant-channel tests: a fast simulated bench with
// short timeouts, the plan's sweep angles, and waits on a run's state through the API.
#pragma once

#include <gtest/gtest.h>

#include <chrono>
#include <map>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>
#include <string>
#include <thread>
#include <vector>

#include "bench_processes.hpp"
#include "calbench/instruments/bench_config.hpp"
#include "calbench/sequences/sequence.hpp"
#include "engine/plan.hpp"
#include "test_time.hpp"

namespace calbench::testing {

using nlohmann::json;

inline const fs::path quick_check = source_dir / "sequences" / "quick-check.json";

// The simulated bench with timeouts short enough for a fault to cost little: meters 0.3 s,
// Modbus 0.2 s; the sweep stage starts (unhomed) at 45 deg, an angle of no position.
inline json fast_fault_bench() {
  json config = read_json(source_dir / "config" / "sim-bench.json");
  for (auto& m : config["meters"]) m["timeout_s"] = 0.3;
  for (auto& s : config["stages"]) s["response_timeout_s"] = 0.2;
  config["simulation"]["stages"]["sweep"]["start_deg"] = 45;
  return config;
}

// The sweep stage's target of each position of quick-check on that bench.
inline std::vector<double> sweep_targets(const json& config) {
  const auto bench = instruments::parse_bench_config(config.dump(), "test bench");
  const auto sequence = sequences::parse_sequence(slurp(quick_check), "quick-check.json", bench);
  std::vector<double> deg;
  for (const auto& p : daemon::make_plan(sequence, bench).positions)
    deg.push_back(p.stage_deg[0].deg);
  return deg;
}

inline std::vector<json> journal_of(const BenchProcesses& bench, const std::string& id) {
  std::vector<json> records;
  std::istringstream in(slurp(bench.run_dir(id) / "journal.jsonl"));
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) records.push_back(json::parse(line));
  return records;
}

inline std::map<std::size_t, int> times_measured(const std::vector<json>& records) {
  std::map<std::size_t, int> times;
  for (const json& r : records)
    if (r["type"] == "reading") ++times[r["position"].get<std::size_t>()];
  return times;
}

// The run's status once it is in a terminal state (or interrupted), from GET /api/v1/runs/ID.
inline json wait_for_run_end(const BenchProcesses& bench, const std::string& id,
                             std::chrono::seconds limit = std::chrono::seconds(60)) {
  const auto api = bench.api();
  const auto deadline = std::chrono::steady_clock::now() + test_support::within(limit);
  json status;
  for (;;) {
    status = json::parse(api.get("/api/v1/runs/" + id).body, nullptr, false);
    const std::string s = status.is_object() ? status.value("state", "") : "";
    if (s == "completed" || s == "failed" || s == "aborted" || s == "interrupted") return status;
    if (std::chrono::steady_clock::now() > deadline) return status;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

// The daemon probes the bench when it starts: a fault armed before the probe ends would hit
// the probe, not the run. Waits (bounded) until every meter has been identified.
inline void wait_for_probe(const BenchProcesses& bench) {
  const auto api = bench.api();
  const auto deadline =
      std::chrono::steady_clock::now() + test_support::within(std::chrono::seconds(5));
  while (std::chrono::steady_clock::now() < deadline) {
    const json b = json::parse(api.get("/api/v1/bench").body, nullptr, false);
    bool all = b.is_object() && b.contains("instruments");
    if (all)
      for (const json& i : b["instruments"]) {
        const bool identified =
            i["identity"].is_string() && !i["identity"].get<std::string>().empty();
        if (i.value("kind", "") == "meter" && !identified) all = false;
      }
    if (all && !b.value("probing", false)) return;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

}  // namespace calbench::testing
