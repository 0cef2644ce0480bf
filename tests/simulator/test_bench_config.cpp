#include <gtest/gtest.h>

#include <filesystem>
#include <nlohmann/json.hpp>

#include "calbench/instruments/bench_config.hpp"

using namespace calbench::instruments;
using calbench::calibration::Axis;
using nlohmann::json;

namespace {

const std::string sim_bench = std::string(CALBENCH_SOURCE_DIR) + "/config/sim-bench.json";

json minimal() {
  return json::parse(R"({
    "schema": "calbench.bench/1",
    "stages": [{"name": "sweep", "endpoint": "modbus-tcp://127.0.0.1:1502?unit=1",
                "kinematics": {"axis": [1, 0, 0], "mounted_on": null}}],
    "meters": [{"name": "dmm-x", "endpoint": "tcp://127.0.0.1:5025", "channel": "u_x"}]
  })");
}

// The error message for a config, or "" when it parses.
std::string error_of(const json& j) {
  try {
    (void)parse_bench_config(j.dump(), "bench.json");
    return "";
  } catch (const BenchConfigError& e) {
    return e.what();
  }
}

}  // namespace

TEST(BenchConfig, ShippedSimBenchParses) {
  const BenchConfig c = load_bench_config(sim_bench);
  ASSERT_EQ(c.stages.size(), 2u);
  EXPECT_EQ(c.sweep_stage().name, "sweep");
  ASSERT_NE(c.index_stage(), nullptr);
  EXPECT_EQ(c.index_stage()->name, "index");
  EXPECT_EQ(c.index_stage()->mounted_on.value_or(""), "sweep");
  EXPECT_EQ(c.sweep_stage().profile.name, "generic");
  ASSERT_TRUE(c.time_scale);
  EXPECT_DOUBLE_EQ(*c.time_scale, 0.01);
  ASSERT_EQ(c.meters.size(), 3u);
  EXPECT_EQ(c.meter_for(Axis::z)->name, "dmm-z");
  ASSERT_TRUE(c.simulation);
  EXPECT_DOUBLE_EQ(c.simulation->sensor.channel[0].offset_v, 8.58);
  EXPECT_DOUBLE_EQ(c.simulation->sensor.channel[2].sensitivity_v_per_g, 1.66);
  EXPECT_DOUBLE_EQ(c.simulation->sensor.channel[2].noise_density_g_per_sqrt_hz, 1e-4);
  EXPECT_NE(c.simulation->sensor.channel[0].k2_g_per_g2, 0);
  EXPECT_NE(c.simulation->sensor.axis_direction[0][1], 0);
  EXPECT_TRUE(c.simulation->control);
  const auto f = c.specific_force_g(90, 90);
  EXPECT_NEAR(f[0], 1, 1e-12);
}

TEST(BenchConfig, RealBenchExampleParses) {
  const std::string path = std::string(CALBENCH_SOURCE_DIR) + "/config/bench-example.json";
  if (!std::filesystem::exists(path)) GTEST_SKIP() << "no " << path;
  const BenchConfig c = load_bench_config(path);
  EXPECT_FALSE(c.time_scale);
  EXPECT_FALSE(c.simulation);
  EXPECT_EQ(c.stages.size(), 2u);
  EXPECT_EQ(c.meters.size(), 3u);
}

TEST(BenchConfig, DefaultsAndOrderingSweepFirst) {
  json j = minimal();
  j["stages"].push_back(j["stages"][0]);
  j["stages"][1]["name"] = "sweep";
  j["stages"][0]["name"] = "index";
  j["stages"][0]["kinematics"] = {{"axis", {0, 0, 1}}, {"mounted_on", "sweep"}};
  const BenchConfig c = parse_bench_config(j.dump(), "bench.json");
  EXPECT_EQ(c.sweep_stage().name, "sweep");
  EXPECT_EQ(c.index_stage()->name, "index");
  EXPECT_DOUBLE_EQ(c.sweep_stage().counts_per_deg, 1000);
  EXPECT_DOUBLE_EQ(c.mains_frequency_hz, 50);
  EXPECT_FALSE(c.time_scale);
  EXPECT_FALSE(c.simulation);
}

TEST(BenchConfig, ErrorsNameFilePointerAndReason) {
  json j = minimal();
  j["schema"] = "calbench.bench/2";
  EXPECT_EQ(error_of(j),
            "bench.json: /schema: must be \"calbench.bench/1\" (got \"calbench.bench/2\")");

  j = minimal();
  j["stages"][0]["speed_deg_per_s"] = 0;
  EXPECT_EQ(error_of(j), "bench.json: /stages/0/speed_deg_per_s: must be > 0 (got 0)");

  j = minimal();
  j["stages"][0]["endpoint"] = "modbus-tcp://127.0.0.1:99999?unit=1";
  EXPECT_NE(error_of(j).find("bench.json: /stages/0/endpoint: "), std::string::npos);

  j = minimal();
  j["meters"][0]["channel"] = "u_w";
  EXPECT_EQ(error_of(j),
            "bench.json: /meters/0/channel: must be one of \"u_x\", \"u_y\", \"u_z\", "
            "\"ref_x\", \"ref_y\" or \"ref_z\" (got \"u_w\")");

  j = minimal();
  j["stages"][0]["kinematics"]["axis"] = {0, 0, 1};
  EXPECT_NE(error_of(j).find("/stages/0/kinematics/axis: the sweep axis is not horizontal"),
            std::string::npos);

  j = minimal();
  j["stages"][0]["speeed_deg_per_s"] = 3;
  EXPECT_EQ(error_of(j),
            "bench.json: /stages/0/speeed_deg_per_s: unknown field (did you mean "
            "\"speed_deg_per_s\"?)");

  j = minimal();
  j["stages"][0]["profile"] = "nonesuch";
  EXPECT_NE(error_of(j).find("bench.json: /stages/0/profile: "), std::string::npos);

  j = minimal();
  j["mains_frequency_hz"] = 55;
  EXPECT_EQ(error_of(j), "bench.json: /mains_frequency_hz: must be one of 50 or 60 (got 55)");

  j = minimal();
  j["meters"].push_back(j["meters"][0]);
  j["meters"][1]["name"] = "dmm-2";
  EXPECT_EQ(error_of(j), "bench.json: /meters/1/channel: channel read by two meters");

  j = minimal();
  j["simulation"] = {{"sensor", {{"u_x", {{"offset_v", "8"}}}}}};
  EXPECT_EQ(error_of(j),
            "bench.json: /simulation/sensor/u_x/offset_v: must be a number (got \"8\")");

  j = minimal();
  j["sensor_mount"] = {{"matrix", {{1, 0, 0}, {0, 1, 0}, {0, 0, 2}}}};
  EXPECT_EQ(error_of(j), "bench.json: /sensor_mount: the sensor mount is not orthonormal");

  EXPECT_NE(std::string([] {
              try {
                (void)parse_bench_config("{ nope", "x.json");
              } catch (const BenchConfigError& e) {
                return std::string(e.what());
              }
              return std::string();
            }())
                .find("x.json:1:4: not valid JSON: syntax error"),
            std::string::npos);
}

TEST(BenchConfig, SensorMountRotationsCompose) {
  json j = minimal();
  j["sensor_mount"] = {{"rotations", {{{"axis", {0, 1, 0}}, {"angle_deg", -90}}}}};
  const BenchConfig c = parse_bench_config(j.dump(), "bench.json");
  const auto f = c.specific_force_g(0, 0);
  EXPECT_NEAR(f[0], 1, 1e-12);
  EXPECT_NEAR(f[2], 0, 1e-12);
}
