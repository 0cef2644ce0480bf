// The simulated bench behind the servers: one StageModel per configured stage, one 34401A per
// meter, the physics that links them, and the clock. Transport-free, so that tests can drive
// it directly; the servers (modbus_server, scpi_server) put it on the wire.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <vector>

#include "calbench/instruments/bench_config.hpp"
#include "calbench/simulator/environment_model.hpp"
#include "calbench/simulator/meter_34401a.hpp"
#include "calbench/simulator/physics.hpp"
#include "calbench/simulator/stage_model.hpp"

namespace calbench::simulator {

// Answers a meter's measurement from a recorded run instead of the physics (replay.hpp).
// Arguments: meter name, the request, the stage angles now. nullopt: nothing recorded there.
using RecordedSamples = std::function<std::optional<SampleBatch>(
    const std::string& meter, const SampleRequest& request, double sweep_deg, double index_deg)>;

class SimBench {
 public:
  struct SimStage {
    const instruments::StageConfig* config;
    StageModel model;
  };
  struct SimMeter {
    const instruments::MeterConfig* config;
    std::unique_ptr<Meter34401A> meter;
  };

  // The bench's environment sensor (bench config `environment`) and the room it measures.
  struct SimEnvironment {
    const instruments::EnvironmentConfig* config;
    EnvironmentModel model;
  };

  // `config` must outlive the bench. time_scale and seed override the config's.
  SimBench(const instruments::BenchConfig& config, std::optional<double> time_scale,
           std::optional<std::uint64_t> seed);
  SimBench(const SimBench&) = delete;  // the meters' sample providers point back at it
  SimBench& operator=(const SimBench&) = delete;

  double now_s() const;  // real seconds since the bench was made
  const TimeScale& time() const { return time_; }
  const instruments::BenchConfig& config() const { return config_; }

  std::vector<SimStage>& stages() { return stages_; }
  std::vector<SimMeter>& meters() { return meters_; }
  SimStage* find_stage(std::string_view name);
  SimMeter* find_meter(std::string_view name);
  SimEnvironment* environment() { return environment_ ? &*environment_ : nullptr; }
  SimEnvironment* find_environment(std::string_view name);

  double sweep_deg(double now_s) const;
  double index_deg(double now_s) const;
  Physics& physics() { return physics_; }

  void set_recorded(RecordedSamples recorded) { recorded_ = std::move(recorded); }

 private:
  std::optional<SampleBatch> samples(std::size_t meter_index, const SampleRequest& request);

  const instruments::BenchConfig& config_;
  TimeScale time_;
  std::chrono::steady_clock::time_point start_;
  Physics physics_;
  std::vector<SimStage> stages_;
  std::vector<SimMeter> meters_;
  std::optional<SimEnvironment> environment_;
  RecordedSamples recorded_;
};

}  // namespace calbench::simulator
