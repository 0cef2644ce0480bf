// Distribution functions the uncertainty budget and the lack-of-fit checks need: Student's t
// (coverage factors), chi-square and F (goodness of fit). Pure functions, no I/O.
#pragma once

#include <limits>

namespace calbench::calibration {

inline constexpr double infinite_dof = std::numeric_limits<double>::infinity();

// Regularised incomplete beta I_x(a, b) and gamma P(a, x) (continued fractions / series).
double regularized_incomplete_beta(double a, double b, double x);
double regularized_lower_gamma(double a, double x);

double student_t_cdf(double t, double dof);  // dof may be infinite_dof (normal)
double chi_square_cdf(double x, double dof);
double f_cdf(double x, double dof1, double dof2);
double standard_normal_cdf(double z);
// The p quantile of F(dof1, dof2): F_{0.975}(10, 10) = 3.717 (confidence intervals of a ratio
// of sample variances).
double f_quantile(double p, double dof1, double dof2);
double standard_normal_quantile(double p);

// Coverage factor k for a two-sided coverage probability p (0.95) with `dof` effective degrees
// of freedom: the t quantile t_{(1+p)/2, dof}; 1.959964 for infinite dof. GUM G.3, table G.2:
// k(dof = 10, 95 %) = 2.228.
double coverage_factor(double dof, double probability = 0.95);

// Welch-Satterthwaite (GUM G.4.1): u_c^4 / sum(u_i^4 / nu_i); infinite when every nu_i is.
double welch_satterthwaite(const double* contributions, const double* dofs, int count);

}  // namespace calbench::calibration
