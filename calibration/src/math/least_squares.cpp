#include "least_squares.hpp"

#include <cmath>
#include <limits>

namespace calbench::calibration::detail {

Eigen::VectorXd singular_values_in_place(Eigen::Ref<Eigen::MatrixXd> a) {
  // Wide: fewer rows than columns, so small; JacobiSVD as it is.
  if (a.rows() < a.cols()) return Eigen::JacobiSVD<Eigen::MatrixXd>(a).singularValues();
  // What JacobiSVD of the tall matrix does, without its two n x k copies (the scaled matrix and
  // its QR preconditioner's): scale by the largest entry, column-pivoting Householder QR, then
  // the two-sided Jacobi SVD of the k x k factor R, whose singular values are those of a
  // (A P = Q R, Q with orthonormal columns). Not the normal matrix A^T A: its eigenvalues square
  // the ratios, and 1e-8 squared is below what a double resolves against 1.
  double scale = a.cwiseAbs().maxCoeff<Eigen::PropagateNaN>();
  if (!std::isfinite(scale))
    return Eigen::VectorXd::Constant(a.cols(), std::numeric_limits<double>::quiet_NaN());
  if (scale == 0) scale = 1;
  a /= scale;
  const Eigen::ColPivHouseholderQR<Eigen::Ref<Eigen::MatrixXd>> qr(a);
  const Eigen::MatrixXd r = qr.matrixQR().topRows(a.cols()).triangularView<Eigen::Upper>();
  return Eigen::JacobiSVD<Eigen::MatrixXd>(r).singularValues() * scale;
}

double column_conditioning(Eigen::MatrixXd design) {
  if (design.cols() == 0 || design.rows() < design.cols()) return 0;
  for (Eigen::Index j = 0; j < design.cols(); ++j) {
    const double n = design.col(j).norm();
    if (n == 0) return 0;
    design.col(j) /= n;
  }
  const Eigen::VectorXd s = singular_values_in_place(design);
  return s(s.size() - 1) / s(0);
}

Eigen::VectorXd least_squares_coefficients(Eigen::MatrixXd design,
                                           const Eigen::VectorXd& observations) {
  const Eigen::ColPivHouseholderQR<Eigen::Ref<Eigen::MatrixXd>> qr(design);
  return qr.solve(observations);
}

LinearFit linear_fit(const Eigen::MatrixXd& design, const Eigen::VectorXd& observations,
                     Eigen::VectorXd coefficients) {
  LinearFit fit;
  fit.coefficients = std::move(coefficients);
  fit.residuals = observations - design * fit.coefficients;
  fit.degrees_of_freedom = design.rows() - design.cols();
  fit.residual_variance =
      fit.degrees_of_freedom > 0 ? fit.residuals.squaredNorm() / double(fit.degrees_of_freedom) : 0;
  const Eigen::MatrixXd normal = design.transpose() * design;
  fit.covariance = fit.residual_variance *
                   normal.ldlt().solve(Eigen::MatrixXd::Identity(design.cols(), design.cols()));
  return fit;
}

LinearFit solve_least_squares(const Eigen::MatrixXd& design, const Eigen::VectorXd& observations) {
  return linear_fit(design, observations, least_squares_coefficients(design, observations));
}

}  // namespace calbench::calibration::detail
