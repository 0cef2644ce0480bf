#include "calbench/calibration/norm.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <string>

#include <Eigen/Dense>
#include <unsupported/Eigen/NonLinearOptimization>

#include "least_squares.hpp"

namespace calbench::calibration {
namespace {

constexpr int parameter_count = 9;  // a_yz, a_zy, a_zx, s_x, s_y, s_z, b_x, b_y, b_z

// Of the quadric design's first singular value (check_conditioning). Measured: the ninth is
// 0.11 on the paper sequence's three tumble planes (calbench-sim), 0.033 on the hand-placed
// Xsens recording; 3.0e-4 on its first two planes, and on its first plane alone the sixth is
// 3.6e-4: noise and nothing else. The limit sits a decade from both.
constexpr double norm_conditioning_limit = 3e-3;

Eigen::Vector3d calibrated(const Eigen::VectorXd& x, const Eigen::Vector3d& u) {
  const Eigen::Vector3d v((u(0) - x(6)) / x(3), (u(1) - x(7)) / x(4), (u(2) - x(8)) / x(5));
  return {v(0) - x(0) * v(1) + x(1) * v(2), v(1) - x(2) * v(2), v(2)};
}

// Residuals r_j = 1 - |f_j| and their analytic Jacobian, in the form Eigen's MINPACK port wants.
struct NormResiduals {
  const Eigen::MatrixXd& u;  // n x 3
  int inputs() const { return parameter_count; }
  int values() const { return int(u.rows()); }

  int operator()(const Eigen::VectorXd& x, Eigen::VectorXd& r) const {
    for (Eigen::Index j = 0; j < u.rows(); ++j)
      r(j) = 1.0 - calibrated(x, u.row(j).transpose()).norm();
    return 0;
  }

  int df(const Eigen::VectorXd& x, Eigen::MatrixXd& jac) const {
    Eigen::Matrix3d t;
    t << 1, -x(0), x(1), 0, 1, -x(2), 0, 0, 1;
    for (Eigen::Index j = 0; j < u.rows(); ++j) {
      const Eigen::Vector3d v((u(j, 0) - x(6)) / x(3), (u(j, 1) - x(7)) / x(4),
                              (u(j, 2) - x(8)) / x(5));
      const Eigen::Vector3d f = t * v;
      const double norm = f.norm();
      const Eigen::RowVector3d dr_df = -f.transpose() / norm;
      jac(j, 0) = dr_df(0) * -v(1);
      jac(j, 1) = dr_df(0) * v(2);
      jac(j, 2) = dr_df(1) * -v(2);
      for (int a = 0; a < 3; ++a) {
        const double dr_dv = dr_df.dot(t.col(a));
        jac(j, 3 + a) = dr_dv * -v(a) / x(3 + a);  // d v_a / d s_a
        jac(j, 6 + a) = dr_dv * -1.0 / x(3 + a);   // d v_a / d b_a
      }
    }
    return 0;
  }
};

// The outputs of static positions lie on an ellipsoid (the norm model's nine parameters are
// those of a general ellipsoid up to a rotation); they determine it only when no other quadric
// passes through them all. Points on one tumble plane lie on a conic, which a 5-dimensional
// family of quadrics contains; points on two planes lie on two conics, contained by the
// ellipsoid and by the pair of planes. So the design matrix of the general quadric
// (x^2, y^2, z^2, xy, xz, yz, x, y, z, 1) has rank 5 on one plane, 8 on two, 9 when the
// positions determine the model: a rank below 9 is refused here, before Levenberg-Marquardt
// spends a thousand iterations wandering along the valley of equivalent answers.
void check_conditioning(const Eigen::MatrixXd& u) {
  // Centred and scaled alike on every channel (not per channel: an output that barely changes
  // must stay small, not be blown up to the size of the others' swing).
  const Eigen::RowVector3d centre = u.colwise().mean();
  double half_range = 0;
  for (int c = 0; c < 3; ++c)
    half_range = std::max(half_range, (u.col(c).maxCoeff() - u.col(c).minCoeff()) / 2.0);
  Eigen::MatrixXd q(u.rows(), 10);
  for (Eigen::Index j = 0; j < u.rows(); ++j) {
    const Eigen::RowVector3d v = (u.row(j) - centre) / half_range;
    q.row(j) << v(0) * v(0), v(1) * v(1), v(2) * v(2), v(0) * v(1), v(0) * v(2), v(1) * v(2), v(0),
        v(1), v(2), 1.0;
  }
  const Eigen::VectorXd s = detail::singular_values_in_place(q);
  int rank = 0;
  for (Eigen::Index k = 0; k < s.size(); ++k)
    if (s(k) > norm_conditioning_limit * s(0)) ++rank;
  if (rank >= 9) return;
  char ratio[32];
  std::snprintf(ratio, sizeof ratio, "%.2g", s(8) / s(0));
  const std::string where = rank <= 5   ? "lie on one tumble plane"
                            : rank == 8 ? "lie on two tumble planes"
                                        : "do not spread over three tumble planes";
  throw CalibrationError("norm model: degenerate geometry: the " + std::to_string(u.rows()) +
                         " positions " + where +
                         " and do not determine all nine parameters (the ninth singular value "
                         "of the quadric design is " +
                         ratio +
                         " of the first, below 0.003); tumble in a third plane or spread "
                         "the orientations");
}

}  // namespace

NormFit fit_norm(std::span<const Position> positions, const NormOptions& options) {
  std::vector<const Position*> used;
  for (const Position& p : positions)
    if (p.has_all_outputs()) used.push_back(&p);
  const auto n = static_cast<Eigen::Index>(used.size());
  if (n < parameter_count)
    throw CalibrationError("norm model: " + std::to_string(n) +
                           " positions with all three outputs are fewer than its 9 parameters");

  Eigen::MatrixXd u(n, 3);
  for (Eigen::Index j = 0; j < n; ++j)
    for (int c = 0; c < 3; ++c) u(j, c) = used[std::size_t(j)]->channel[c].mean;

  // Start as calibration-models.md says: bias at the mean, scale at half the range.
  Eigen::VectorXd x = Eigen::VectorXd::Zero(parameter_count);
  for (int c = 0; c < 3; ++c) {
    const double half_range = (u.col(c).maxCoeff() - u.col(c).minCoeff()) / 2.0;
    if (!(half_range > 0))
      throw CalibrationError(std::string("norm model: degenerate geometry: output ") + "xyz"[c] +
                             " never changes; the positions must turn every axis through gravity");
    x(3 + c) = half_range;
    x(6 + c) = u.col(c).mean();
  }

  check_conditioning(u);

  NormResiduals residuals{u};
  // In a scope of its own: the minimiser keeps an n x 9 Jacobian and four n-vectors of its own,
  // which need not coexist with the Jacobian checked below.
  int iterations = 0;
  {
    Eigen::LevenbergMarquardt<NormResiduals> lm(residuals);
    lm.parameters.maxfev = options.max_iterations * (parameter_count + 1);
    lm.parameters.xtol = 1e-14;
    lm.parameters.ftol = 1e-14;
    const auto status = lm.minimize(x);
    using namespace Eigen::LevenbergMarquardtSpace;
    const bool converged = status == RelativeReductionTooSmall || status == RelativeErrorTooSmall ||
                           status == RelativeErrorAndReductionTooSmall ||
                           status == CosinusTooSmall || status == FtolTooSmall ||
                           status == XtolTooSmall || status == GtolTooSmall;
    if (!converged)
      throw CalibrationError("norm model: Levenberg-Marquardt did not converge (status " +
                             std::to_string(int(status)) + " after " + std::to_string(lm.iter) +
                             " iterations)");
    iterations = int(lm.iter);
  }

  // A well-spread set determines all nine parameters; a poor one leaves J^T J singular.
  Eigen::MatrixXd jac(n, parameter_count);
  residuals.df(x, jac);
  // In units of the scale (per g) for bias and scale, so that counts and volts compare alike.
  for (int a = 0; a < 3; ++a) {
    jac.col(3 + a) *= x(3 + a);
    jac.col(6 + a) *= x(3 + a);
  }
  const Eigen::VectorXd s = detail::singular_values_in_place(jac);
  // Measured: 0.055 on the hand-placed Xsens recording, 0.35 on three tumble planes, 2.6e-5 on
  // the two planes of the paper's sequence (a_yz trades against s_y there).
  if (!(s(s.size() - 1) > 1e-3 * s(0)))
    throw CalibrationError("norm model: degenerate geometry: the " + std::to_string(n) +
                           " positions do not determine all nine parameters (are they on two "
                           "planes?); spread the orientations");

  NormFit fit;
  fit.positions = used.size();
  fit.misalignment_rad = {x(0), x(1), x(2)};
  for (int c = 0; c < 3; ++c) {
    fit.scale_per_g[c] = x(3 + c);
    fit.bias[c] = x(6 + c);
  }
  Eigen::VectorXd r(n);
  residuals(x, r);
  fit.residual_rms_g = std::sqrt(r.squaredNorm() / double(n));
  fit.iterations = iterations;
  return fit;
}

Vector3 apply_norm(const NormFit& fit, const Vector3& output) {
  Eigen::VectorXd x(parameter_count);
  x << fit.misalignment_rad.yz, fit.misalignment_rad.zy, fit.misalignment_rad.zx,
      fit.scale_per_g[0], fit.scale_per_g[1], fit.scale_per_g[2], fit.bias[0], fit.bias[1],
      fit.bias[2];
  const Eigen::Vector3d f = calibrated(x, Eigen::Vector3d(output[0], output[1], output[2]));
  return {f(0), f(1), f(2)};
}

}  // namespace calbench::calibration
