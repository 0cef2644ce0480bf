// The simulated room an environment sensor measures: a slow drift, a slower wander and a small
// noise on the temperature and the relative humidity (instruments::SimEnvironmentOptions,
// config/README.md "simulation.environment"). A function of the bench's physical time and the
// seed alone: the same instant reads the same values whoever asks and however often, so a run
// is reproducible whatever the engine's request pattern.
#pragma once

#include <cstdint>

#include "calbench/instruments/environment_config.hpp"
#include "calbench/simulator/physics.hpp"

namespace calbench::simulator {

class EnvironmentModel {
 public:
  EnvironmentModel(instruments::SimEnvironmentOptions options, TimeScale time, std::uint64_t seed)
      : options_(options), time_(time), seed_(seed) {}

  // At `real_s` real seconds since the bench started (physical time = real / time scale; a
  // bench with time scale 0 drifts in real time).
  double temperature_degc(double real_s) const;
  double relative_humidity_pct(double real_s) const;  // clamped to 0..100
  double physical_s(double real_s) const;

  // The transmitter's sensor element fails (a fault): its registers report the failure.
  void set_failed(bool failed) { failed_ = failed; }
  bool failed() const { return failed_; }

 private:
  // A standard normal draw for the transmitter's update period holding physical_s, per stream.
  double noise(double physical_s, std::uint64_t stream) const;

  instruments::SimEnvironmentOptions options_;
  TimeScale time_;
  std::uint64_t seed_;
  bool failed_ = false;
};

}  // namespace calbench::simulator
