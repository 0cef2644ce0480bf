// The bench config (schema "calbench.bench/1"): the stages, the meters, the kinematics that turn
// stage angles into the specific force on the sensor, and for a simulated bench its time scale
// and the simulated sensor. One parser shared by calbench-sim and calbenchd; config/README.md
// documents every field.
#pragma once

#include <array>
#include <cstdint>
#include <filesystem>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "calbench/calibration/kinematics.hpp"
#include "calbench/calibration/sensor_model.hpp"
#include "calbench/calibration/types.hpp"
#include "calbench/calibration/uncertainty.hpp"
#include "calbench/instruments/environment_config.hpp"
#include "calbench/instruments/notify_config.hpp"
#include "calbench/instruments/register_map.hpp"

namespace calbench::instruments {

// One thing wrong with a bench config: where (a JSON Pointer, or for text that is not JSON a line
// and column) and why.
struct BenchConfigProblem {
  std::string pointer;  // "" for the whole document
  std::string reason;
  std::size_t line = 0, column = 0;  // set for JSON syntax errors
  bool operator==(const BenchConfigProblem&) const = default;
};

// Every problem found at once, one per line of what():
// "FILE: /stages/1/speed_deg_per_s: must be > 0 (got 0)", "FILE:3:14: syntax error ...".
class BenchConfigError : public std::runtime_error {
 public:
  BenchConfigError(std::string source, std::string json_pointer, const std::string& reason);
  BenchConfigError(std::string source, std::vector<BenchConfigProblem> problems);
  const std::string& source() const { return source_; }
  const std::string& json_pointer() const { return problems_.front().pointer; }  // the first
  const std::vector<BenchConfigProblem>& problems() const { return problems_; }

 private:
  std::string source_;
  std::vector<BenchConfigProblem> problems_;
};

// "HOST:PORT" or "[IPV6]:PORT", port 0..65535 (0: any free port).
struct ListenAddress {
  std::string host;  // without the brackets
  std::uint16_t port = 0;
};
// Throws std::invalid_argument saying what is wrong ("the port 70000 is outside 0..65535").
ListenAddress parse_listen_address(std::string_view text);

// The `daemon` object: calbenchd's settings (docs/cli.md, calbenchd). Absent members are
// nullopt.
struct DaemonConfig {
  std::optional<std::string> listen;              // checked by parse_listen_address
  std::optional<std::string> token;               // non-empty, visible ASCII
  std::optional<std::uint64_t> body_limit_bytes;  // 1 KiB .. 1 GiB
};
inline constexpr std::uint64_t min_daemon_body_limit_bytes = 1024;
inline constexpr std::uint64_t max_daemon_body_limit_bytes = 1ull << 30;

struct StageConfig {
  std::string name;
  std::string endpoint;        // a modbus-tcp:// or modbus-rtu:// URI (uri.hpp), as written
  RegisterMapProfile profile;  // built-in or inline; its counts_per_deg is the stage's
  double counts_per_deg = 1000;
  std::array<double, 2> soft_limits_deg{-370, 370};
  double speed_deg_per_s = 30;
  double acceleration_deg_per_s2 = 60;
  double tolerance_deg = 0.05;
  double settle_s = 0.5;  // the daemon's wait after in-position (scaled by time_scale)
  // How far short of a target the stage turns to reach it from the side the plan wants (more
  // than the gear's backlash); 0: no approach moves.
  double approach_deg = 1.0;
  double response_timeout_s = 0.5;  // Modbus response timeout
  calibration::Vector3 axis{1, 0, 0};
  std::optional<std::string> mounted_on;  // nullopt: the sweep stage, mounted on the world
  std::string asset;  // its asset number in the record store; "" when none is given
};

struct MeterConfig {
  std::string name;
  std::string endpoint;                              // a tcp:// or serial:// SCPI URI
  calibration::Axis channel = calibration::Axis::x;  // "u_x" | "u_y" | "u_z"
  // "ref_x" | "ref_y" | "ref_z": the meter reads one element of the multisensor on `channel`, a
  // single-sensor reference for the noise gain. The engine reads it with its channel's meter
  // (same integration), journals it as ref_x.., and no calibration uses it.
  bool reference = false;
  double timeout_s = 5;
  std::string asset;  // its asset number in the record store; "" when none is given
};

// Per-stage options of the simulated stage.
struct SimStageOptions {
  double start_deg = 0;  // position at simulator start (not homed)
  bool homed_at_start = false;
  double in_position_settle_s = 0.05;  // motion end to the in-position bit, physical seconds
};

// Options of the simulated meters.
struct SimMeterOptions {
  std::string idn = "HEWLETT-PACKARD,34401A,0,11-5-2";
};

struct SimulationConfig {
  std::uint64_t seed = 1;
  // defaults: the paper's multisensor; `multisensor` set: its elements (config/README.md)
  calibration::SensorModel sensor;
  std::vector<std::pair<std::string, SimStageOptions>> stages;  // by stage name
  SimMeterOptions meter;
  std::optional<std::string> control;  // tcp://HOST:PORT of the fault control endpoint
  SimEnvironmentOptions environment;   // the simulated room (simulation.environment)

  const SimStageOptions& stage_options(std::string_view stage_name) const;
};

struct BenchConfig {
  std::string schema = "calbench.bench/1";
  std::string name;
  double mains_frequency_hz = 50;
  std::optional<double> time_scale;  // present for a simulated bench
  std::vector<StageConfig> stages;   // the sweep stage first, then the index stage if any
  std::vector<MeterConfig> meters;
  calibration::Matrix3 sensor_mount = calibration::identity_matrix3;
  std::optional<SimulationConfig> simulation;
  std::optional<DaemonConfig> daemon;
  std::optional<NotifyConfig> notify;  // the `notify` object (notify_config.hpp)
  // The record store's location (store::open_record_store), as written; nullopt: the daemon's
  // default (DATA/records.sqlite) unless calbenchd --store gives one.
  std::optional<std::string> store;
  // The `environment` object: a T/RH transmitter (environment_config.hpp); nullopt: none, and
  // the run's conditions are the sequence's declared ones.
  std::optional<EnvironmentConfig> environment;
  // The Type B inputs of the uncertainty budget as the `uncertainty_inputs` object declares
  // them, each with its source; what it leaves out keeps the defaults (the 34401A's 1-year
  // tables, the sweep stage's encoder count, standard gravity with no uncertainty). The range,
  // NPLC and autozero are the sequence's: the daemon sets them per run (budget_inputs.hpp).
  calibration::TypeBInputs uncertainty_inputs;
  bool uncertainty_inputs_declared = false;
  std::string source;  // the file name (or label) the config came from

  const StageConfig& sweep_stage() const { return stages.front(); }
  const StageConfig* index_stage() const { return stages.size() > 1 ? &stages[1] : nullptr; }
  const StageConfig* find_stage(std::string_view stage_name) const;
  const MeterConfig* find_meter(std::string_view meter_name) const;
  const MeterConfig* meter_for(calibration::Axis channel) const;  // not a reference
  const MeterConfig* reference_meter_for(calibration::Axis channel) const;
  calibration::BenchKinematics kinematics() const;
  // Specific force in the sensor frame (g) at the stage angles (index_deg ignored without an
  // index stage).
  calibration::Vector3 specific_force_g(double sweep_deg, double index_deg) const;
};

// Validates against the bench-config JSON Schema (instruments/bench.schema.json, embedded), then
// checks what needs more than the schema (names, URIs, registers, kinematics); throws
// BenchConfigError naming `source` with every problem found.
BenchConfig parse_bench_config(std::string_view json_text, std::string_view source);
BenchConfig load_bench_config(const std::filesystem::path& path);

std::string_view bench_schema_text();  // the embedded schema

}  // namespace calbench::instruments
