// The drivers against the real calbench-sim (build/bin/calbench-sim), on every kind of link
// the simulator serves: SCPI on a LAN socket, on a serial-device-server socket (RS-232 rules)
// and on a pseudo-terminal; Modbus TCP (generic) and Modbus RTU on a pseudo-terminal
// (oriental-az). The readings are checked against the forward sensor model at the angles the
// stages report, so driver, protocol and physics agree end to end.
#include <gtest/gtest.h>
#include <poll.h>
#include <sys/inotify.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "../child_process.hpp"
#include "calbench/instruments/bench_config.hpp"
#include "calbench/instruments/environment_sensor.hpp"
#include "calbench/instruments/errors.hpp"
#include "calbench/instruments/meter_34401a.hpp"
#include "calbench/instruments/modbus_stage.hpp"
#include "test_time.hpp"

namespace ci = calbench::instruments;
namespace fs = std::filesystem;
using calbench::test::ChildProcess;

namespace {

// Waits for `name` to appear in `dir` (the simulator renames it into place) with inotify.
bool wait_for_file(const fs::path& dir, const std::string& name,
                   std::chrono::milliseconds timeout) {
  const int fd = inotify_init1(IN_CLOEXEC);
  if (fd < 0) return false;
  inotify_add_watch(fd, dir.c_str(), IN_MOVED_TO | IN_CLOSE_WRITE | IN_CREATE);
  const auto deadline = std::chrono::steady_clock::now() + calbench::test_support::within(timeout);
  bool found = fs::exists(dir / name);
  while (!found) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) break;
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(left.count())) > 0) {
      char buf[4096];
      (void)::read(fd, buf, sizeof buf);
    }
    found = fs::exists(dir / name);
  }
  ::close(fd);
  return found;
}

class DriversVsSim : public ::testing::Test {
 protected:
  static constexpr double time_scale = 0.01;

  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("calbench-drivers-sim-" + std::to_string(::getpid()));
    fs::create_directories(dir_);
    std::ifstream in(std::string(CALBENCH_SOURCE_DIR) + "/config/sim-bench.json");
    ASSERT_TRUE(in) << "config/sim-bench.json missing";
    nlohmann::json config = nlohmann::json::parse(in);
    customize(config);
    std::ofstream(dir_ / "bench.json") << config.dump(2);
    sim_.emplace(std::vector<std::string>{CALBENCH_SIM_PATH, "--config",
                                          (dir_ / "bench.json").string(), "--time-scale",
                                          std::to_string(time_scale), "--ready-file",
                                          (dir_ / "ready.json").string(), "--log-level", "warn"});
    ASSERT_TRUE(wait_for_file(dir_, "ready.json", std::chrono::seconds(20)))
        << "calbench-sim did not write its ready file";
    bench_ = ci::load_bench_config(dir_ / "ready.json");
  }

  // One meter of each link kind, and the index stage as an oriental-az drive on RTU.
  virtual void customize(nlohmann::json& config) {
    config["meters"][1]["endpoint"] = "tcp://127.0.0.1:0?rs232=1";
    config["meters"][2]["endpoint"] =
        "serial:///dev/ptmx?baud=9600&data=8&parity=none&stop=2&flow=none";
    config["stages"][1]["endpoint"] =
        "modbus-rtu:///dev/ptmx?baud=19200&data=8&parity=even&stop=1&unit=2";
    config["stages"][1]["profile"] = "oriental-az";
    config["stages"][1]["counts_per_deg"] = 100;
  }

  void TearDown() override {
    if (sim_) {
      const int status = sim_->stop();
      EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "status " << status;
    }
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }

  std::unique_ptr<ci::ModbusStage> stage(const ci::StageConfig& s) {
    ci::StageOptions o;
    o.speed_deg_per_s = s.speed_deg_per_s;
    o.acceleration_deg_per_s2 = s.acceleration_deg_per_s2;
    o.tolerance_deg = s.tolerance_deg;
    o.min_deg = s.soft_limits_deg[0];
    o.max_deg = s.soft_limits_deg[1];
    ci::RegisterMapProfile profile = s.profile;
    profile.counts_per_deg = s.counts_per_deg;
    return std::make_unique<ci::ModbusStage>(s.name, ci::parse_modbus_uri(s.endpoint), profile, o,
                                             pool_.get(ci::parse_modbus_uri(s.endpoint)));
  }

  fs::path dir_;
  std::optional<ChildProcess> sim_;
  ci::BenchConfig bench_;
  ci::ModbusLinkPool pool_;
};

}  // namespace

TEST_F(DriversVsSim, StagesHomeMoveAndKeepTheirSoftLimits) {
  auto sweep = stage(bench_.stages[0]);
  auto index = stage(bench_.stages[1]);
  EXPECT_EQ(index->profile().name, "oriental-az");
  sweep->home();
  index->home();
  EXPECT_NEAR(sweep->move_to(90.0).position_deg, 90.0, 0.05);
  EXPECT_NEAR(index->move_to(-45.0).position_deg, -45.0, 0.05);
  EXPECT_NEAR(sweep->position_deg(), 90.0, 0.05);
  EXPECT_THROW((void)sweep->move_to(400.0), ci::SoftLimitError);
}

TEST_F(DriversVsSim, MetersReadThePhysicsAtTheStageAngles) {
  ASSERT_TRUE(bench_.simulation.has_value());
  auto sweep = stage(bench_.stages[0]);
  auto index = stage(bench_.stages[1]);
  sweep->home();
  index->home();
  ci::MeterOptions mo;
  mo.mains_hz = bench_.mains_frequency_hz;
  mo.time_scale = time_scale;
  std::vector<std::unique_ptr<ci::Meter34401A>> meters;
  for (const auto& m : bench_.meters) {
    meters.push_back(std::make_unique<ci::Meter34401A>(m.name, ci::parse_scpi_uri(m.endpoint), mo));
    meters.back()->open();
    EXPECT_EQ(meters.back()->identity(), "HEWLETT-PACKARD,34401A,0,11-5-2");
    ci::Meter34401AConfig c;
    c.range_v = 10.0;
    c.nplc = 1.0;
    c.sample_count = 10;
    meters.back()->configure(c);
  }
  std::vector<ci::Meter34401A*> all;
  for (auto& m : meters) all.push_back(m.get());
  for (const double sweep_deg : {0.0, 90.0, 180.0}) {
    const double at_deg = sweep->move_to(sweep_deg).position_deg;
    const auto f_g = bench_.specific_force_g(at_deg, index->position_deg());
    const auto expected_v = bench_.simulation->sensor.noiseless_output_v(f_g);
    const auto results = ci::measure_together(all);
    ASSERT_EQ(results.size(), 3u);
    for (std::size_t i = 0; i < 3; ++i) {
      const auto c =
          static_cast<std::size_t>(calbench::calibration::index_of(bench_.meters[i].channel));
      EXPECT_EQ(results[i].samples.size(), 10u);
      EXPECT_EQ(results[i].overload_count(), 0u);
      EXPECT_NEAR(results[i].mean_v(), expected_v[c], 1e-3)
          << bench_.meters[i].name << " at sweep " << sweep_deg << " deg";
      EXPECT_GT(results[i].std_dev_v(), 0.0);  // noise, not a constant
    }
  }
  for (auto& m : meters) m->close();
}

namespace {

// Both stages on one RS-485 line (a pty the simulator links at a path), told apart by unit id.
class DriversVsSimMultiDrop : public DriversVsSim {
 protected:
  void customize(nlohmann::json& config) override {
    const std::string line =
        "modbus-rtu://" + (dir_ / "rs485").string() + "?baud=19200&data=8&parity=even&stop=1&unit=";
    config["stages"][0]["endpoint"] = line + "1";
    config["stages"][1]["endpoint"] = line + "2";
    config["stages"][1]["profile"] = "oriental-az";
    config["stages"][1]["counts_per_deg"] = 100;
  }
};

}  // namespace

TEST_F(DriversVsSimMultiDrop, TwoUnitsShareOneRtuLine) {
  auto sweep = stage(bench_.stages[0]);
  auto index = stage(bench_.stages[1]);
  ASSERT_EQ(sweep->link(), index->link());  // one libmodbus context for the line
  sweep->home();
  index->home();
  EXPECT_NEAR(sweep->move_to(30.0).position_deg, 30.0, 0.05);
  EXPECT_NEAR(index->move_to(60.0).position_deg, 60.0, 0.05);
  EXPECT_NEAR(sweep->position_deg(), 30.0, 0.05);
  EXPECT_NEAR(index->position_deg(), 60.0, 0.05);
}

namespace {

// The index stage as a Leadshine drive in PR mode (speed in rpm, acceleration in ms per
// 1000 rpm, the alarm reset through the control word) on the simulator's TCP link.
class DriversVsSimLeadshine : public DriversVsSim {
 protected:
  void customize(nlohmann::json& config) override {
    config["stages"][1]["profile"] = "leadshine-pr";
    config["stages"][1]["counts_per_deg"] = 100000.0 / 360.0;  // 10:1 on 10000 pulses a turn
  }
};

}  // namespace

TEST_F(DriversVsSimLeadshine, TheSimulatorServesTheLeadshineMap) {
  auto index = stage(bench_.stages[1]);
  EXPECT_EQ(index->profile().name, "leadshine-pr");
  const int unit = ci::parse_modbus_uri(bench_.stages[1].endpoint).unit;
  index->home();
  EXPECT_EQ(index->homed(), true);
  EXPECT_NEAR(index->move_to(45.0).position_deg, 45.0, 0.05);
  EXPECT_NEAR(index->position_deg(), 45.0, 0.05);
  // The speed register holds rpm: 30 deg/s x 100000 / 360 counts/deg = 8333 counts/s, 50 rpm.
  const double speed_counts = bench_.stages[1].speed_deg_per_s * 100000.0 / 360.0;
  const auto rpm = index->link()->read_registers(unit, 0x6203, 1, "test: PR0 speed");
  EXPECT_EQ(rpm[0], std::llround(speed_counts * 60.0 / 10000.0));
  index->reset_alarm();  // 0x1111 into 0x1801: served, not an exception
  EXPECT_EQ(index->read_state().alarm_code, 0);
}

namespace {

// An XY-MD02 on an RTU line of its own (a pseudo-terminal at its factory 9600 8N1), as the
// simulator serves it from its profile.
class DriversVsSimEnvironment : public DriversVsSim {
 protected:
  void customize(nlohmann::json& config) override {
    config["environment"] = {
        {"name", "room"},
        {"endpoint", "modbus-rtu:///dev/ptmx?baud=9600&data=8&parity=none&stop=1&unit=1"},
        {"profile", "xy-md02"}};
  }
};

}  // namespace

TEST_F(DriversVsSimEnvironment, TheTransmitterReadsTheSimulatedRoomOverRtu) {
  ASSERT_TRUE(bench_.environment);
  const ci::ModbusUri uri = ci::parse_modbus_uri(bench_.environment->endpoint);
  ASSERT_TRUE(uri.is_rtu());
  ci::EnvironmentSensor sensor("room", uri, bench_.environment->profile, pool_.get(uri));
  const ci::EnvironmentReading first = sensor.read();
  // The room's defaults (config/README.md): 22.8 degC and 45 %RH, a slow drift and wander.
  EXPECT_NEAR(first.temperature_degc, 22.8, 0.5);
  ASSERT_TRUE(first.relative_humidity_pct);
  EXPECT_NEAR(*first.relative_humidity_pct, 45.0, 2.0);
  // Tenths, as the register holds them.
  EXPECT_NEAR(first.temperature_degc * 10, std::round(first.temperature_degc * 10), 1e-6);
  const ci::EnvironmentReading second = sensor.read();
  EXPECT_NEAR(second.temperature_degc, first.temperature_degc, 0.3);
  // A holding-register map on an input-register transmitter: exception 2, not a value.
  ci::EnvironmentSensor wrong("room", uri, ci::novus_rht485_profile(), pool_.get(uri));
  EXPECT_THROW((void)wrong.read(), ci::ModbusExceptionError);
}
