// The simulated room (a seeded slow drift of temperature and humidity) and the environment
// sensor's faults in the fault engine.
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>

#include "calbench/instruments/bench_config.hpp"
#include "calbench/simulator/environment_model.hpp"
#include "calbench/simulator/faults.hpp"
#include "calbench/simulator/sim_bench.hpp"

namespace cs = calbench::simulator;
namespace ci = calbench::instruments;

namespace {

ci::SimEnvironmentOptions quiet() {
  ci::SimEnvironmentOptions o;
  o.temperature_noise_degc = 0;
  o.humidity_noise_pct = 0;
  return o;
}

}  // namespace

TEST(EnvironmentModel, DriftsSlowlyInPhysicalTime) {
  ci::SimEnvironmentOptions o = quiet();
  o.temperature_wander_degc = 0;
  o.humidity_wander_pct = 0;
  // At time scale 0.01, 36 real seconds are one physical hour.
  const cs::EnvironmentModel m(o, cs::TimeScale{0.01}, 1);
  EXPECT_DOUBLE_EQ(m.temperature_degc(0), 22.8);
  EXPECT_NEAR(m.temperature_degc(36.0), 22.8 + 0.6, 1e-9);
  EXPECT_NEAR(m.relative_humidity_pct(36.0), 45.0 - 2.0, 1e-9);
  // Time scale 0 (an instant bench) drifts in real time.
  const cs::EnvironmentModel instant(o, cs::TimeScale{0.0}, 1);
  EXPECT_NEAR(instant.temperature_degc(3600.0), 23.4, 1e-9);
}

TEST(EnvironmentModel, TheWanderHasItsPeriodAndTheHumidityStaysInRange) {
  ci::SimEnvironmentOptions o = quiet();
  o.temperature_drift_degc_per_h = 0;
  const cs::EnvironmentModel m(o, cs::TimeScale{1.0}, 1);
  EXPECT_NEAR(m.temperature_degc(o.wander_period_s / 4), 22.8 + o.temperature_wander_degc, 1e-9);
  EXPECT_NEAR(m.temperature_degc(o.wander_period_s), 22.8, 1e-9);
  o.humidity_drift_pct_per_h = -100;
  const cs::EnvironmentModel dry(o, cs::TimeScale{1.0}, 1);
  EXPECT_DOUBLE_EQ(dry.relative_humidity_pct(3 * 3600.0), 0.0);
}

TEST(EnvironmentModel, TheNoiseIsSeededAndTheSameAtTheSameInstant) {
  const ci::SimEnvironmentOptions o;  // with noise
  const cs::EnvironmentModel a(o, cs::TimeScale{1.0}, 7), b(o, cs::TimeScale{1.0}, 7);
  const cs::EnvironmentModel other(o, cs::TimeScale{1.0}, 8);
  int differ = 0;
  double sum = 0, sum2 = 0;
  const cs::EnvironmentModel clean(quiet(), cs::TimeScale{1.0}, 7);
  for (int s = 0; s < 2000; ++s) {
    const double t = s + 0.5;
    EXPECT_EQ(a.temperature_degc(t), b.temperature_degc(t));
    EXPECT_EQ(a.temperature_degc(t), a.temperature_degc(t));  // asked again: the same
    differ += a.temperature_degc(t) != other.temperature_degc(t);
    const double noise = a.temperature_degc(t) - clean.temperature_degc(t);
    sum += noise;
    sum2 += noise * noise;
  }
  EXPECT_GT(differ, 1900);
  // The noise is normal with the declared standard deviation (0.02 degC).
  EXPECT_NEAR(sum / 2000, 0.0, 0.003);
  EXPECT_NEAR(std::sqrt(sum2 / 2000), 0.02, 0.002);
}

TEST(EnvironmentFaults, TheSensorTakesTheLinksKindsAndItsOwnFailure) {
  std::ifstream in(std::string(CALBENCH_SOURCE_DIR) + "/config/sim-environment.json");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const ci::BenchConfig config = ci::parse_bench_config(text, "sim-environment.json");
  cs::SimBench bench(config, 0.0, std::nullopt);
  cs::FaultEngine faults(bench);
  ASSERT_TRUE(bench.find_environment("room"));
  cs::FaultSpec silence;
  silence.target = "room";
  silence.kind = cs::FaultKind::silence;
  EXPECT_NO_THROW(faults.add(silence, 0));
  EXPECT_TRUE(faults.on_request("room", 0).silence);
  EXPECT_FALSE(faults.on_request("room", 0).silence) << "count 1";
  cs::FaultSpec overload = silence;
  overload.kind = cs::FaultKind::overload;
  EXPECT_THROW(faults.add(overload, 0), std::invalid_argument);
  cs::FaultSpec failure = silence;
  failure.kind = cs::FaultKind::sensor_failure;
  EXPECT_FALSE(bench.environment()->model.failed());
  faults.add(failure, 0);
  EXPECT_TRUE(bench.environment()->model.failed());
  faults.clear();
  EXPECT_FALSE(bench.environment()->model.failed());
  failure.target = "dmm-x";
  EXPECT_THROW(faults.add(failure, 0), std::invalid_argument);
  EXPECT_EQ(
      cs::fault_from_json(nlohmann::json{{"target", "room"}, {"kind", "sensor_failure"}}).kind,
      cs::FaultKind::sensor_failure);
}
