// Internal: the linear least-squares core shared by the tumble and matrix fits.
#pragma once

#include <Eigen/Dense>

namespace calbench::calibration::detail {

struct LinearFit {
  Eigen::VectorXd coefficients;
  Eigen::MatrixXd covariance;    // s^2 (X^T X)^-1
  Eigen::VectorXd residuals;     // y - X c
  double residual_variance = 0;  // RSS / (N - p)
  Eigen::Index degrees_of_freedom = 0;
};

// The singular values of a, largest first, as JacobiSVD gives them to within rounding; for a
// tall a computed in its own storage (left overwritten): a fit's tall designs are the largest
// blocks it allocates, and JacobiSVD would copy one twice.
Eigen::VectorXd singular_values_in_place(Eigen::Ref<Eigen::MatrixXd> a);

// Ratio of the smallest to the largest singular value of X with unit-norm columns: 0 for
// columns that are linearly dependent, 1 for orthogonal ones. By value: it works in the
// design's own storage, so that a caller passing a temporary pays for no copy.
double column_conditioning(Eigen::MatrixXd design);

inline constexpr double rank_tolerance = 1e-8;

// Requires rows > cols and a full-rank design (checked by the callers, who know what to say).
LinearFit solve_least_squares(const Eigen::MatrixXd& design, const Eigen::VectorXd& observations);

// solve_least_squares in two steps, for a caller that can build its design twice rather than
// hold it and its decomposition's copy at once: the coefficients by column-pivoting QR in the
// design's own storage (pass a temporary), then the residuals and covariance from the design.
Eigen::VectorXd least_squares_coefficients(Eigen::MatrixXd design,
                                           const Eigen::VectorXd& observations);
LinearFit linear_fit(const Eigen::MatrixXd& design, const Eigen::VectorXd& observations,
                     Eigen::VectorXd coefficients);

}  // namespace calbench::calibration::detail
