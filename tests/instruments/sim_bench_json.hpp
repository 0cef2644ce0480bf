// config/sim-bench.json as JSON: the bench config tests start from it and change one field.
#pragma once

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

inline const std::filesystem::path source_dir =
    std::filesystem::path(CALBENCH_INSTRUMENTS_TEST_DIR).parent_path().parent_path();

inline nlohmann::json sim_bench() {
  std::ifstream in(source_dir / "config/sim-bench.json");
  return nlohmann::json::parse(in);
}
