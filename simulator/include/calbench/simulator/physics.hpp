// The simulated sensor on the simulated stages: stage angles in, one noisy voltage per reading
// out. Each channel has its own seeded noise stream, so a run is reproducible reading by
// reading whatever order the meters are read in.
#pragma once

#include <array>
#include <cstdint>

#include "calbench/calibration/kinematics.hpp"
#include "calbench/calibration/sensor_model.hpp"

namespace calbench::simulator {

class Physics {
 public:
  Physics(calibration::BenchKinematics kinematics, calibration::SensorModel sensor,
          std::uint64_t seed);

  calibration::Vector3 specific_force_g(double sweep_deg, double index_deg) const;
  // One reading of channel c integrated over integration_time_s (0: noiseless).
  double sample_v(calibration::Axis c, double sweep_deg, double index_deg,
                  double integration_time_s);
  // One reading of the multisensor's reference element on channel c (needs a multisensor).
  double reference_sample_v(calibration::Axis c, double sweep_deg, double index_deg,
                            double integration_time_s);
  const calibration::SensorModel& sensor() const { return sensor_; }

 private:
  calibration::BenchKinematics kinematics_;
  calibration::SensorModel sensor_;
  std::array<calibration::NormalSource, 3> noise_;
  std::array<calibration::NormalSource, 3> reference_noise_;
};

// Real time <-> physical time. time_scale 1: real time; 0.01: a hundred times faster;
// 0: every duration is zero (motion and integration are instant).
struct TimeScale {
  double scale = 1.0;
  // Physical seconds elapsed between two real instants (infinite when scale is 0).
  double physical_elapsed_s(double real_from_s, double real_to_s) const;
  // Real seconds a physical duration takes.
  double real_s(double physical_s) const { return physical_s * scale; }
};

}  // namespace calbench::simulator
