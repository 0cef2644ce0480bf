#include "calbench/simulator/sim_bench.hpp"

#include "calbench/instruments/uri.hpp"

namespace calbench::simulator {
namespace {

calibration::SensorModel sensor_of(const instruments::BenchConfig& c) {
  return c.simulation ? c.simulation->sensor : calibration::paper_multisensor();
}

}  // namespace

SimBench::SimBench(const instruments::BenchConfig& config, std::optional<double> time_scale,
                   std::optional<std::uint64_t> seed)
    : config_(config),
      time_{time_scale.value_or(config.time_scale.value_or(1.0))},
      start_(std::chrono::steady_clock::now()),
      physics_(config.kinematics(), sensor_of(config),
               seed.value_or(config.simulation ? config.simulation->seed : 1)) {
  const instruments::SimulationConfig defaults;
  const instruments::SimulationConfig& sim = config.simulation ? *config.simulation : defaults;
  for (const instruments::StageConfig& s : config.stages) {
    const instruments::SimStageOptions& o = sim.stage_options(s.name);
    StageParams p;
    p.counts_per_deg = s.counts_per_deg;
    p.soft_limits_deg = s.soft_limits_deg;
    p.speed_counts_per_s = s.speed_deg_per_s * s.counts_per_deg;
    p.acceleration_counts_per_s2 = s.acceleration_deg_per_s2 * s.counts_per_deg;
    p.in_position_settle_s = o.in_position_settle_s;
    p.start_deg = o.start_deg;
    p.homed_at_start = o.homed_at_start;
    stages_.push_back({&s, StageModel(p, time_)});
  }
  if (config.environment)
    environment_.emplace(SimEnvironment{
        &*config.environment,
        EnvironmentModel(sim.environment, time_,
                         seed.value_or(config.simulation ? config.simulation->seed : 1))});
  for (std::size_t i = 0; i < config.meters.size(); ++i) {
    const instruments::MeterConfig& m = config.meters[i];
    Meter34401A::Options o;
    o.idn = sim.meter.idn;
    o.mains_frequency_hz = config.mains_frequency_hz;
    o.rs232 = instruments::parse_scpi_uri(m.endpoint).rs232_rules();
    o.time = time_;
    meters_.push_back(
        {&m, std::make_unique<Meter34401A>(
                 m.name, o, [this, i](const SampleRequest& r) { return samples(i, r); })});
  }
}

double SimBench::now_s() const {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - start_).count();
}

SimBench::SimStage* SimBench::find_stage(std::string_view name) {
  for (SimStage& s : stages_)
    if (s.config->name == name) return &s;
  return nullptr;
}

SimBench::SimMeter* SimBench::find_meter(std::string_view name) {
  for (SimMeter& m : meters_)
    if (m.config->name == name) return &m;
  return nullptr;
}

SimBench::SimEnvironment* SimBench::find_environment(std::string_view name) {
  return environment_ && environment_->config->name == name ? &*environment_ : nullptr;
}

double SimBench::sweep_deg(double now_s) const { return stages_.front().model.position_deg(now_s); }

double SimBench::index_deg(double now_s) const {
  return stages_.size() > 1 ? stages_[1].model.position_deg(now_s) : 0.0;
}

std::optional<SampleBatch> SimBench::samples(std::size_t meter_index, const SampleRequest& r) {
  const instruments::MeterConfig& m = *meters_[meter_index].config;
  if (recorded_) {
    // The angles at the first sample: the stage is at rest while a position is measured.
    return recorded_(m.name, r, sweep_deg(r.first_sample_s), index_deg(r.first_sample_s));
  }
  SampleBatch batch;
  batch.values_v.reserve(r.count);
  for (std::size_t k = 0; k < r.count; ++k) {
    const double t = r.first_sample_s + r.period_s * static_cast<double>(k);
    batch.values_v.push_back(
        m.reference
            ? physics_.reference_sample_v(m.channel, sweep_deg(t), index_deg(t),
                                          r.integration_time_s)
            : physics_.sample_v(m.channel, sweep_deg(t), index_deg(t), r.integration_time_s));
  }
  return batch;
}

}  // namespace calbench::simulator
