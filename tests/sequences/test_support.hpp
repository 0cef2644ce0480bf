// Shared by the sequence tests: the shipped bench configs and a small valid sequence to break.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>

#include "calbench/instruments/bench_config.hpp"
#include "calbench/sequences/sequence.hpp"

namespace calbench::sequences::test {

inline std::filesystem::path source_dir() { return CALBENCH_SOURCE_DIR; }

inline const instruments::BenchConfig& sim_bench() {
  static const instruments::BenchConfig bench =
      instruments::load_bench_config(source_dir() / "config/sim-bench.json");
  return bench;
}

inline const instruments::BenchConfig& example_bench() {
  static const instruments::BenchConfig bench =
      instruments::load_bench_config(source_dir() / "config/bench-example.json");
  return bench;
}

// Valid on both shipped benches; each test breaks one thing.
inline nlohmann::json valid_sequence() {
  return nlohmann::json::parse(R"({
    "schema": "calbench.sequence/1",
    "name": "t",
    "meter": { "range_v": 10, "nplc": 1, "samples_per_position": 3 },
    "steps": [
      { "type": "home" },
      { "type": "move", "stage": "index", "position_deg": 90 },
      { "type": "sweep", "stage": "sweep", "axis": "X", "start_deg": 0, "step_deg": 60,
        "count": 6 },
      { "type": "dwell", "readings": 10 },
      { "type": "prompt", "message": "turn it" },
      { "type": "park" }
    ]
  })");
}

inline std::vector<ValidationError> validate(const nlohmann::json& doc,
                                             const instruments::BenchConfig& bench = sim_bench()) {
  return validate_sequence(doc.dump(2), "t.json", bench);
}

}  // namespace calbench::sequences::test
