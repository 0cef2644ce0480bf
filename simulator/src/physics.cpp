#include "calbench/simulator/physics.hpp"

#include <limits>

namespace calbench::simulator {

Physics::Physics(calibration::BenchKinematics kinematics, calibration::SensorModel sensor,
                 std::uint64_t seed)
    : kinematics_(kinematics),
      sensor_(sensor),
      // Distinct, fixed streams per channel; the constant spreads neighbouring seeds apart.
      noise_{calibration::NormalSource(seed * 0x9E3779B97F4A7C15ULL + 1),
             calibration::NormalSource(seed * 0x9E3779B97F4A7C15ULL + 2),
             calibration::NormalSource(seed * 0x9E3779B97F4A7C15ULL + 3)},
      reference_noise_{calibration::NormalSource(seed * 0x9E3779B97F4A7C15ULL + 4),
                       calibration::NormalSource(seed * 0x9E3779B97F4A7C15ULL + 5),
                       calibration::NormalSource(seed * 0x9E3779B97F4A7C15ULL + 6)} {}

calibration::Vector3 Physics::specific_force_g(double sweep_deg, double index_deg) const {
  return calibration::specific_force_g(kinematics_, sweep_deg, index_deg);
}

double Physics::sample_v(calibration::Axis c, double sweep_deg, double index_deg,
                         double integration_time_s) {
  // The noise is drawn even when it is zero: the streams stay aligned reading by reading.
  return sensor_.sample_v(c, specific_force_g(sweep_deg, index_deg), integration_time_s,
                          noise_[calibration::index_of(c)]);
}

double Physics::reference_sample_v(calibration::Axis c, double sweep_deg, double index_deg,
                                   double integration_time_s) {
  // Its own streams: the reference's noise is drawn apart from the sum's (each channel's
  // statistics are modelled, not their cross-correlation).
  return sensor_.reference_sample_v(c, specific_force_g(sweep_deg, index_deg), integration_time_s,
                                    reference_noise_[calibration::index_of(c)]);
}

double TimeScale::physical_elapsed_s(double real_from_s, double real_to_s) const {
  if (scale <= 0) return std::numeric_limits<double>::infinity();
  return (real_to_s - real_from_s) / scale;
}

}  // namespace calbench::simulator
