// The journal as the tests read it: each line as raw JSON (the on-disk format, keys and all),
// and the same lines as the records library reads them.
#pragma once

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "calbench/records/records.hpp"

namespace calbench::daemon::testing {

inline std::vector<nlohmann::json> raw_journal(const std::filesystem::path& path) {
  std::vector<nlohmann::json> out;
  std::ifstream in(path);
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) out.push_back(nlohmann::json::parse(line));
  return out;
}

inline std::vector<records::Record> typed(const std::vector<nlohmann::json>& lines) {
  std::vector<records::Record> out;
  for (const nlohmann::json& j : lines) out.push_back(records::record_from_json(j));
  return out;
}

}  // namespace calbench::daemon::testing
