#include "least_squares.hpp"

namespace calbench::calibration::detail {

double column_conditioning(const Eigen::MatrixXd& design) {
  if (design.cols() == 0 || design.rows() < design.cols()) return 0;
  Eigen::MatrixXd normalized = design;
  for (Eigen::Index j = 0; j < normalized.cols(); ++j) {
    const double n = normalized.col(j).norm();
    if (n == 0) return 0;
    normalized.col(j) /= n;
  }
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(normalized);
  const auto& s = svd.singularValues();
  return s(s.size() - 1) / s(0);
}

LinearFit solve_least_squares(const Eigen::MatrixXd& design, const Eigen::VectorXd& observations) {
  LinearFit fit;
  const Eigen::ColPivHouseholderQR<Eigen::MatrixXd> qr(design);
  fit.coefficients = qr.solve(observations);
  fit.residuals = observations - design * fit.coefficients;
  fit.degrees_of_freedom = design.rows() - design.cols();
  fit.residual_variance =
      fit.degrees_of_freedom > 0 ? fit.residuals.squaredNorm() / double(fit.degrees_of_freedom) : 0;
  const Eigen::MatrixXd normal = design.transpose() * design;
  fit.covariance = fit.residual_variance *
                   normal.ldlt().solve(Eigen::MatrixXd::Identity(design.cols(), design.cols()));
  return fit;
}

}  // namespace calbench::calibration::detail
