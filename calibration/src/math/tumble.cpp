#include "calbench/calibration/tumble.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>
#include <string>

#include "least_squares.hpp"
#include "tumble_design.hpp"

namespace calbench::calibration {
namespace {

constexpr double deg_per_rad = 180.0 / std::numbers::pi;

using detail::parameter_count;
using detail::parameters_of;
using detail::Term;

std::optional<double> present(double v) {
  return std::isnan(v) ? std::nullopt : std::optional<double>(v);
}

}  // namespace

TumbleFit fit_tumble(std::span<const Position> positions, Axis axis, const TumbleOptions& options) {
  const std::string label = std::string("axis ") + name_of(axis);
  const detail::TumbleDesign design = detail::tumble_design(positions, axis, options.harmonics);
  const std::vector<const Position*>& used = design.used;
  const detail::TumbleGeometry& g = design.geometry;
  const std::vector<Term>& terms = design.terms;
  const std::size_t n = used.size();

  const Eigen::MatrixXd& x = design.x;
  Eigen::VectorXd y(static_cast<Eigen::Index>(n));
  for (std::size_t r = 0; r < n; ++r) y(Eigen::Index(r)) = used[r]->channel[index_of(axis)].mean;
  const detail::LinearFit lin = detail::solve_least_squares(x, y);

  TumbleFit fit;
  fit.axis = axis;
  fit.pendulous_axis = g.pendulous;
  fit.pendulous_direction = g.pendulous_direction;
  fit.positions = n;
  for (const Position* p : used) fit.readings += p->channel[index_of(axis)].count;
  fit.harmonics_requested = options.harmonics;
  fit.harmonic_a_v.assign(std::size_t(options.harmonics) + 1, std::nullopt);
  fit.harmonic_b_v.assign(std::size_t(options.harmonics) + 1, std::nullopt);

  for (std::size_t c = 0; c < terms.size(); ++c) {
    const Term& t = terms[c];
    const double v = lin.coefficients(static_cast<int>(c));
    if (t.kind == Term::constant) fit.harmonic_a_v[0] = v;
    if (t.kind == Term::cosine) fit.harmonic_a_v[std::size_t(t.order)] = v;
    if (t.kind == Term::sine) fit.harmonic_b_v[std::size_t(t.order)] = v;
  }
  const detail::Slots& slots = design.slots;
  for (int k = 1; k <= options.harmonics; ++k)
    if (fit.harmonic_a_v[std::size_t(k)] && fit.harmonic_b_v[std::size_t(k)])
      fit.harmonics_resolved = k;

  const Eigen::VectorXd p = parameters_of(lin.coefficients, slots);
  if (!(std::fabs(p(0)) > 0))
    throw CalibrationError(
        label + ": the fitted scale factor is zero: the output does not follow the angle");

  // Uncertainties: propagate the coefficient covariance through the inversion by its Jacobian
  // (central differences; the inversion is a smooth rational function of the coefficients).
  Eigen::MatrixXd jacobian(parameter_count, lin.coefficients.size());
  for (Eigen::Index j = 0; j < lin.coefficients.size(); ++j) {
    const double h = 1e-6 * std::max(1.0, std::fabs(lin.coefficients(j)));
    Eigen::VectorXd up = lin.coefficients, down = lin.coefficients;
    up(j) += h;
    down(j) -= h;
    jacobian.col(j) = (parameters_of(up, slots) - parameters_of(down, slots)) / (2 * h);
  }
  for (Eigen::Index r = 0; r < jacobian.rows(); ++r)
    if (std::isnan(p(r))) jacobian.row(r).setZero();
  const Eigen::MatrixXd cov = jacobian * lin.covariance * jacobian.transpose();
  const auto u = [&](int r) { return std::sqrt(std::max(0.0, cov(r, r))); };
  const auto u_if = [&](int r) {
    return std::isnan(p(r)) ? std::nullopt : std::optional<double>(u(r));
  };

  fit.scale_factor_v_per_g = p(0);
  fit.bias_g = p(1);
  fit.bias_v = p(2);
  fit.k2_g_per_g2 = present(p(3));
  fit.k3_g_per_g3 = present(p(4));
  fit.misalignment_p_rad = present(p(5));
  fit.cross_coupling_ip_g_per_g2 = present(p(6));
  fit.misalignment_o_rad = present(p(7));
  fit.uncertainty = {u(0), u(1), u(2), u_if(3), u_if(4), u_if(5), u_if(7), u_if(6)};

  fit.degrees_of_freedom = std::size_t(lin.degrees_of_freedom);
  fit.residual_rms_v = std::sqrt(lin.residuals.squaredNorm() / double(n));
  fit.angle_deg.reserve(n);
  fit.output_v.reserve(n);
  fit.residual_v.reserve(n);
  for (std::size_t r = 0; r < n; ++r) {
    // [0, 360) as the plan writes angle_deg, so that residuals and readings name one angle.
    const double deg = std::fmod(g.theta_rad[r] * deg_per_rad + 360.0, 360.0);
    fit.angle_deg.push_back(deg >= 360.0 - 1e-9 ? 0.0 : deg);
    fit.output_v.push_back(y(Eigen::Index(r)));
    fit.residual_v.push_back(lin.residuals(Eigen::Index(r)));
  }
  return fit;
}

double apply_tumble(const TumbleFit& fit, double output_v) {
  const double k2 = fit.k2_g_per_g2.value_or(0.0);
  const double k3 = fit.k3_g_per_g3.value_or(0.0);
  const double target = output_v / fit.scale_factor_v_per_g - fit.bias_g;
  // Newton on a + K2 a^2 + K3 a^3 = target; K2, K3 are small, so the linear guess is close.
  double a = target;
  for (int i = 0; i < 50; ++i) {
    const double residual = a + k2 * a * a + k3 * a * a * a - target;
    const double slope = 1 + 2 * k2 * a + 3 * k3 * a * a;
    if (slope == 0) break;
    const double step = residual / slope;
    a -= step;
    if (std::fabs(step) < 1e-15 * std::max(1.0, std::fabs(a))) break;
  }
  return a;
}

}  // namespace calbench::calibration
