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
int spanned_dimensions(Eigen::MatrixXd forces) {
  const Eigen::VectorXd s = detail::singular_values_in_place(forces);
  int rank = 0;
  for (Eigen::Index i = 0; i < s.size(); ++i)
    if (s(i) > 1e-6 * s(0)) ++rank;
  return rank;
}

}  // namespace

namespace {

struct Regressor {
  int first = -1, second = -1;  // -1, -1: the constant; first only: linear; both: product
  double at(const Vector3& f) const {
    if (first < 0) return 1.0;
    if (second < 0) return f[std::size_t(first)];
    return f[std::size_t(first)] * f[std::size_t(second)];
  }
};

Eigen::MatrixXd design(const std::vector<Regressor>& terms,
                       const std::vector<const Position*>& used) {
  Eigen::MatrixXd x(Eigen::Index(used.size()), Eigen::Index(terms.size()));
  for (std::size_t r = 0; r < used.size(); ++r)
    for (std::size_t c = 0; c < terms.size(); ++c)
      x(Eigen::Index(r), Eigen::Index(c)) = terms[c].at(*used[r]->specific_force_g);
  return x;
}

MatrixFit fit_matrix_model(std::span<const Position> positions, bool extended) {
  std::vector<const Position*> used;
  MatrixFit fit;
  // A sweep uses every position: reserving for all of them allocates once instead of doubling.
  used.reserve(positions.size());
  fit.position_index.reserve(positions.size());
  for (std::size_t i = 0; i < positions.size(); ++i) {
    const Position& p = positions[i];
    if (p.specific_force_g && p.has_all_outputs()) {
      used.push_back(&p);
      fit.position_index.push_back(i);
    }
  }
  const char* name = extended ? "extended matrix model" : "matrix model";
  const auto n = static_cast<Eigen::Index>(used.size());
  if (n <= parameters_per_channel)
    throw CalibrationError(
        std::string(name) + ": " + std::to_string(n) +
        " positions with the specific force and all three outputs; it needs at least " +
        std::to_string(parameters_per_channel + 1) + " (4 parameters per channel + 1)");

  const std::vector<Regressor> forces{{0, -1}, {1, -1}, {2, -1}};
  const std::vector<Regressor> linear{{-1, -1}, {0, -1}, {1, -1}, {2, -1}};
  // The outputs, read from the positions where needed rather than copied into an n x 3 matrix.
  const auto u = [&](Eigen::Index r, int c) { return used[std::size_t(r)]->channel[c].mean; };
  // The designs are temporaries, rebuilt where needed (cheap: products of f), so that none is
  // kept through the channels' fits.
  const int dimensions = spanned_dimensions(design(forces, used));
  if (dimensions < 3 || detail::column_conditioning(design(linear, used)) < detail::rank_tolerance)
    throw CalibrationError(
        std::string(name) + ": degenerate geometry: the specific force spans " +
        std::to_string(dimensions) +
        " dimension(s) with an offset; it needs three (tumbles in at least two planes)");

  fit.positions = used.size();
  fit.extended = extended;
  std::size_t dof = std::size_t(-1);
  for (int c = 0; c < 3; ++c) {
    std::vector<Regressor> terms = linear;
    if (extended) {
      // The channel's own square first, then what else the data separate, in that order.
      const int j = (c + 1) % 3, k = (c + 2) % 3;
      const std::vector<Regressor> candidates{{c, c}, {c, j}, {c, k}, {j, k}, {j, j}, {k, k}};
      for (const Regressor& candidate : candidates) {
        std::vector<Regressor> trial = terms;
        trial.push_back(candidate);
        if (Eigen::Index(trial.size()) + 1 >= n) continue;
        if (detail::column_conditioning(design(trial, used)) > detail::rank_tolerance)
          terms = std::move(trial);
      }
    }
    Eigen::VectorXd y(n);
    for (Eigen::Index r = 0; r < n; ++r) y(r) = u(r, c);
    // The design built twice, decomposed in place and then multiplied, rather than held with
    // a decomposition's copy of it: the two were this fit's largest blocks. Two statements: a
    // by-value argument lives to the end of its full expression.
    Eigen::VectorXd coefficients = detail::least_squares_coefficients(design(terms, used), y);
    const detail::LinearFit lin =
        detail::linear_fit(design(terms, used), y, std::move(coefficients));
    fit.offset_v[c] = lin.coefficients(0);
    fit.offset_uncertainty_v[c] = std::sqrt(lin.covariance(0, 0));
    for (int k = 0; k < 3; ++k) {
      fit.sensitivity_v_per_g[c][k] = lin.coefficients(1 + k);
      fit.sensitivity_uncertainty_v_per_g[c][k] = std::sqrt(lin.covariance(1 + k, 1 + k));
    }
    for (std::size_t t = linear.size(); t < terms.size(); ++t) {
      const auto i = Eigen::Index(t);
      fit.second_order[c].push_back({terms[t].first, terms[t].second, lin.coefficients(i),
                                     std::sqrt(std::max(0.0, lin.covariance(i, i)))});
      if (terms[t].first == c && terms[t].second == c) {
        // K2 = q_cc / S_cc, its uncertainty from the 2x2 covariance of (S_cc, q_cc).
        const double s = lin.coefficients(1 + c), q = lin.coefficients(i);
        const double ds = -q / (s * s), dq = 1 / s;
        const double var = ds * ds * lin.covariance(1 + c, 1 + c) + dq * dq * lin.covariance(i, i) +
                           2 * ds * dq * lin.covariance(1 + c, i);
        fit.k2_g_per_g2[c] = q / s;
        fit.k2_uncertainty_g_per_g2[c] = std::sqrt(std::max(0.0, var));
      }
    }
    fit.residual_rms_v[c] = std::sqrt(lin.residuals.squaredNorm() / double(n));
    dof = std::min(dof, std::size_t(lin.degrees_of_freedom));
    fit.residual_v[c].reserve(std::size_t(n));
    fit.fitted_v[c].reserve(std::size_t(n));
    for (Eigen::Index r = 0; r < n; ++r) {
      fit.residual_v[c].push_back(lin.residuals(r));
      fit.fitted_v[c].push_back(u(r, c) - lin.residuals(r));
    }
  }
  fit.degrees_of_freedom = dof;

  const Eigen::Matrix3d s = to_eigen(fit.sensitivity_v_per_g);
  const Eigen::FullPivLU<Eigen::Matrix3d> lu(s);
  if (!lu.isInvertible())
    throw CalibrationError(std::string(name) + ": the fitted sensitivity matrix is singular");
  double sum_squares = 0;
  for (Eigen::Index r = 0; r < n; ++r) {
    const Vector3 out{u(r, 0), u(r, 1), u(r, 2)};
    const Vector3 f = apply_matrix(fit, out);
    const Vector3& truth = *used[std::size_t(r)]->specific_force_g;
    for (int c = 0; c < 3; ++c) sum_squares += (f[c] - truth[c]) * (f[c] - truth[c]);
  }
  fit.residual_rms_g = std::sqrt(sum_squares / double(3 * n));
  return fit;
}

}  // namespace

MatrixFit fit_matrix(std::span<const Position> positions) {
  return fit_matrix_model(positions, false);
}

MatrixFit fit_matrix_extended(std::span<const Position> positions) {
  return fit_matrix_model(positions, true);
}

Vector3 apply_matrix(const MatrixFit& fit, const Vector3& output_v) {
  const Eigen::Vector3d u(output_v[0], output_v[1], output_v[2]);
  const Eigen::Vector3d b(fit.offset_v[0], fit.offset_v[1], fit.offset_v[2]);
  const Eigen::FullPivLU<Eigen::Matrix3d> lu(to_eigen(fit.sensitivity_v_per_g));
  Eigen::Vector3d f = lu.solve(u - b);
  bool any = false;
  for (const auto& terms : fit.second_order) any = any || !terms.empty();
  // The second-order terms are small (1e-3 of S f): the iteration contracts fast.
  for (int iteration = 0; any && iteration < 50; ++iteration) {
    Eigen::Vector3d q = Eigen::Vector3d::Zero();
    for (int c = 0; c < 3; ++c)
      for (const SecondOrderTerm& t : fit.second_order[std::size_t(c)])
        q(c) += t.coefficient_v * f(t.first) * f(t.second);
    const Eigen::Vector3d next = lu.solve(u - b - q);
    const double step = (next - f).norm();
    f = next;
    if (step < 1e-15) break;
  }
  return {f(0), f(1), f(2)};
}

}  // namespace calbench::calibration
