// The bench config's parts for the record store: each stage's and meter's `asset`, the `store`
// location, and what is refused (with its pointer).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "calbench/instruments/bench_config.hpp"
#include "sim_bench_json.hpp"

namespace {

using calbench::instruments::BenchConfigError;
using calbench::instruments::parse_bench_config;

std::string first_pointer(const nlohmann::json& doc) {
  try {
    (void)parse_bench_config(doc.dump(), "bench.json");
  } catch (const BenchConfigError& e) {
    return e.json_pointer();
  }
  return "(accepted)";
}

TEST(BenchRecords, AssetsAndTheStoreAreRead) {
  nlohmann::json doc = sim_bench();
  doc["stages"][0]["asset"] = "ST-0001";
  doc["meters"][2]["asset"] = "DMM-0003";
  doc["store"] = "postgresql:service=calbench-lab";
  const auto bench = parse_bench_config(doc.dump(), "bench.json");
  EXPECT_EQ(bench.find_stage(doc["stages"][0]["name"].get<std::string>())->asset, "ST-0001");
  EXPECT_EQ(bench.find_meter(doc["meters"][2]["name"].get<std::string>())->asset, "DMM-0003");
  EXPECT_EQ(bench.find_meter(doc["meters"][0]["name"].get<std::string>())->asset, "");
  EXPECT_EQ(bench.store, "postgresql:service=calbench-lab");
}

TEST(BenchRecords, WithoutThemNothingChanges) {
  const auto bench = parse_bench_config(sim_bench().dump(), "bench.json");
  EXPECT_FALSE(bench.store);
  for (const auto& m : bench.meters) EXPECT_EQ(m.asset, "");
  for (const auto& s : bench.stages) EXPECT_EQ(s.asset, "");
}

TEST(BenchRecords, AWrongAssetOrStoreIsRefusedAtItsPointer) {
  nlohmann::json doc = sim_bench();
  doc["meters"][1]["asset"] = "";
  EXPECT_EQ(first_pointer(doc), "/meters/1/asset");
  doc = sim_bench();
  doc["stages"][1]["asset"] = 17;
  EXPECT_EQ(first_pointer(doc), "/stages/1/asset");
  doc = sim_bench();
  doc["store"] = "";
  EXPECT_EQ(first_pointer(doc), "/store");
  doc = sim_bench();
  doc["store"] = nlohmann::json::object();
  EXPECT_EQ(first_pointer(doc), "/store");
}

}  // namespace
