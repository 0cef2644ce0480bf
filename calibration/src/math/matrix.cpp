#include "calbench/calibration/matrix.hpp"

#include <cmath>
#include <string>

#include "least_squares.hpp"

namespace calbench::calibration {
namespace {

constexpr int parameters_per_channel = 4;  // offset and one row of S

Eigen::Matrix3d to_eigen(const Matrix3& m) {
  Eigen::Matrix3d e;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) e(r, c) = m[r][c];
  return e;
}

// The number of independent directions the specific force spans, from its singular values.
int spanned_dimensions(const Eigen::MatrixXd& forces) {
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(forces);
  const auto& s = svd.singularValues();
  int rank = 0;
  for (Eigen::Index i = 0; i < s.size(); ++i)
    if (s(i) > 1e-6 * s(0)) ++rank;
  return rank;
}

}  // namespace

MatrixFit fit_matrix(std::span<const Position> positions) {
  std::vector<const Position*> used;
  for (const Position& p : positions)
    if (p.specific_force_g && p.has_all_outputs()) used.push_back(&p);
  const auto n = static_cast<Eigen::Index>(used.size());
  if (n <= parameters_per_channel)
    throw CalibrationError(
        "matrix model: " + std::to_string(n) +
        " positions with the specific force and all three outputs; it needs at least " +
        std::to_string(parameters_per_channel + 1) + " (4 parameters per channel + 1)");

  Eigen::MatrixXd x(n, parameters_per_channel);
  Eigen::MatrixXd u(n, 3);
  for (Eigen::Index r = 0; r < n; ++r) {
    const Position& p = *used[std::size_t(r)];
    x(r, 0) = 1.0;
    for (int c = 0; c < 3; ++c) {
      x(r, 1 + c) = (*p.specific_force_g)[c];
      u(r, c) = p.channel[c].mean;
    }
  }
  const int dimensions = spanned_dimensions(x.rightCols(3));
  if (dimensions < 3 || detail::column_conditioning(x) < detail::rank_tolerance)
    throw CalibrationError(
        "matrix model: degenerate geometry: the specific force spans " +
        std::to_string(dimensions) +
        " dimension(s) with an offset; it needs three (tumbles in at least two planes)");

  MatrixFit fit;
  fit.positions = used.size();
  for (int c = 0; c < 3; ++c) {
    const detail::LinearFit lin = detail::solve_least_squares(x, u.col(c));
    fit.offset_v[c] = lin.coefficients(0);
    fit.offset_uncertainty_v[c] = std::sqrt(lin.covariance(0, 0));
    for (int k = 0; k < 3; ++k) {
      fit.sensitivity_v_per_g[c][k] = lin.coefficients(1 + k);
      fit.sensitivity_uncertainty_v_per_g[c][k] = std::sqrt(lin.covariance(1 + k, 1 + k));
    }
    fit.residual_rms_v[c] = std::sqrt(lin.residuals.squaredNorm() / double(n));
    fit.degrees_of_freedom = std::size_t(lin.degrees_of_freedom);
  }

  const Eigen::Matrix3d s = to_eigen(fit.sensitivity_v_per_g);
  const Eigen::FullPivLU<Eigen::Matrix3d> lu(s);
  if (!lu.isInvertible())
    throw CalibrationError("matrix model: the fitted sensitivity matrix is singular");
  double sum_squares = 0;
  for (Eigen::Index r = 0; r < n; ++r) {
    const Eigen::Vector3d b(fit.offset_v[0], fit.offset_v[1], fit.offset_v[2]);
    const Eigen::Vector3d f = lu.solve(u.row(r).transpose() - b);
    sum_squares += (f - x.row(r).rightCols(3).transpose()).squaredNorm();
  }
  fit.residual_rms_g = std::sqrt(sum_squares / double(3 * n));
  return fit;
}

Vector3 apply_matrix(const MatrixFit& fit, const Vector3& output_v) {
  const Eigen::Vector3d u(output_v[0], output_v[1], output_v[2]);
  const Eigen::Vector3d b(fit.offset_v[0], fit.offset_v[1], fit.offset_v[2]);
  const Eigen::Vector3d f = to_eigen(fit.sensitivity_v_per_g).fullPivLu().solve(u - b);
  return {f(0), f(1), f(2)};
}

}  // namespace calbench::calibration
