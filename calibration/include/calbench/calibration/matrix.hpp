// Three-axis linear model, 12 parameters: u = b + S f, one least-squares problem per channel
// on the regressors (1, f_x, f_y, f_z). Needs the specific force to span three dimensions.
#pragma once

#include "calbench/calibration/types.hpp"

namespace calbench::calibration {

struct MatrixFit {
  std::size_t positions = 0;
  Vector3 offset_v{};
  Matrix3 sensitivity_v_per_g{};  // row c: channel c's response to f_x, f_y, f_z
  double residual_rms_g = 0;      // RMS over positions and components of S^-1 (u - b) - f
  std::size_t degrees_of_freedom = 0;
  Vector3 offset_uncertainty_v{};
  Matrix3 sensitivity_uncertainty_v_per_g{};
  Vector3 residual_rms_v{};  // per channel
};

MatrixFit fit_matrix(std::span<const Position> positions);

// f = S^-1 (u - b), in g.
Vector3 apply_matrix(const MatrixFit& fit, const Vector3& output_v);

}  // namespace calbench::calibration
