// The bench config's `environment` object (an environment sensor the engine reads at the start
// and the end of every sweep, and every `read_every_positions` positions) and, for a simulated
// bench, `simulation.environment` (the simulated room's slow drift). config/README.md documents
// both.
#pragma once

#include <cstddef>
#include <nlohmann/json_fwd.hpp>
#include <string>

#include "calbench/instruments/environment_sensor.hpp"

namespace calbench::instruments {

struct EnvironmentConfig {
  std::string name = "environment";  // unique among the stages and meters
  std::string endpoint;              // a modbus-tcp:// or modbus-rtu:// URI, as written
  EnvironmentProfile profile = xy_md02_profile();
  // 0: at the start and the end of every sweep only; N: also before every N-th position.
  std::size_t read_every_positions = 0;
  // true: a sensor that still fails after the bounded retry fails the run, as a meter does (the
  // certificate states measured conditions); false: the fault is journaled and the run goes on
  // with the conditions it could read.
  bool required = true;
  double response_timeout_s = 0.5;
};

// The simulated room: temperature(t) = start + drift x t + wander x sin(2 pi t / period) +
// noise, the same for the humidity, t in the bench's physical hours (the time scale applied);
// the noise is normal, seeded from simulation.seed.
struct SimEnvironmentOptions {
  double start_temperature_degc = 22.8;
  double temperature_drift_degc_per_h = 0.6;
  double temperature_wander_degc = 0.15;
  double start_relative_humidity_pct = 45.0;
  double humidity_drift_pct_per_h = -2.0;
  double humidity_wander_pct = 0.5;
  double wander_period_s = 1800;
  double temperature_noise_degc = 0.02;
  double humidity_noise_pct = 0.1;
};

// A problem in one of them: the JSON pointer and why (parse_bench_config reports it with the
// other problems of the config).
struct EnvironmentConfigProblem {
  std::string pointer;
  std::string reason;
};

// Both throw EnvironmentConfigProblem; the schema has checked the types and ranges already.
EnvironmentConfig parse_environment_config(const nlohmann::json& j, const std::string& pointer);
SimEnvironmentOptions parse_sim_environment(const nlohmann::json& j, const std::string& pointer);

}  // namespace calbench::instruments
