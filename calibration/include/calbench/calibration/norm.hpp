// Gravity-norm model, 9 parameters, as in imu_tk (Tedaldi, Pretto, Menegatti, ICRA 2014):
//   f = T K (u - b),  K = diag(1/s),  T = [[1, -a_yz, a_zy], [0, 1, -a_zx], [0, 0, 1]]
// minimising sum (1 - |f|)^2 by Levenberg-Marquardt. Needs no platform angles.
#pragma once

#include "calbench/calibration/types.hpp"

namespace calbench::calibration {

struct NormOptions {
  int max_iterations = 200;
};

struct NormMisalignment {
  double yz = 0;
  double zy = 0;
  double zx = 0;
};

struct NormFit {
  std::size_t positions = 0;
  Vector3 bias{};         // output units
  Vector3 scale_per_g{};  // output units per g
  NormMisalignment misalignment_rad;
  double residual_rms_g = 0;  // RMS of 1 - |f|
  int iterations = 0;
};

NormFit fit_norm(std::span<const Position> positions, const NormOptions& options = {});

Vector3 apply_norm(const NormFit& fit, const Vector3& output);

}  // namespace calbench::calibration
