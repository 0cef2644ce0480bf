// Three-axis linear model, 12 parameters: u = b + S f, one least-squares problem per channel
// on the regressors (1, f_x, f_y, f_z). Needs the specific force to span three dimensions.
#pragma once

#include <optional>
#include <vector>

#include "calbench/calibration/types.hpp"

namespace calbench::calibration {

// A second-order term f_first * f_second of one channel (V/g^2).
struct SecondOrderTerm {
  int first = 0;
  int second = 0;
  double coefficient_v = 0;
  double uncertainty_v = 0;
};

struct MatrixFit {
  std::size_t positions = 0;
  Vector3 offset_v{};
  Matrix3 sensitivity_v_per_g{};  // row c: channel c's response to f_x, f_y, f_z
  double residual_rms_g = 0;      // RMS over positions and components of S^-1 (u - b) - f
  std::size_t degrees_of_freedom = 0;
  Vector3 offset_uncertainty_v{};
  Matrix3 sensitivity_uncertainty_v_per_g{};
  Vector3 residual_rms_v{};  // per channel

  // The extended model only: per channel the second-order terms the data determine, the
  // channel's own f_c^2 first (K1 K2, so K2 = coefficient / S_cc), then the cross products and
  // the other squares as far as they are separable (|f| = 1 makes 1, f_x^2, f_y^2, f_z^2
  // dependent: at most two squares per channel). Empty for the 12-parameter model.
  bool extended = false;
  std::array<std::vector<SecondOrderTerm>, 3> second_order;
  std::array<std::optional<double>, 3> k2_g_per_g2;
  std::array<std::optional<double>, 3> k2_uncertainty_g_per_g2;

  std::vector<std::size_t> position_index;        // of each position used, in the input span
  std::array<std::vector<double>, 3> residual_v;  // per channel, per position used
  std::array<std::vector<double>, 3> fitted_v;    // the model's output there
};

MatrixFit fit_matrix(std::span<const Position> positions);
// The matrix model with the second-order terms: u = b + S f + sum q_jk f_j f_k.
MatrixFit fit_matrix_extended(std::span<const Position> positions);

// f = S^-1 (u - b), in g; for the extended model solved by fixed-point iteration on
// f = S^-1 (u - b - q(f)).
Vector3 apply_matrix(const MatrixFit& fit, const Vector3& output_v);

}  // namespace calbench::calibration
