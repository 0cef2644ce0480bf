#include "calbench/calibration/tumble.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>
#include <string>

#include "least_squares.hpp"
#include "tumble_geometry.hpp"

namespace calbench::calibration {
namespace {

constexpr double deg_per_rad = 180.0 / std::numbers::pi;

// One regressor column of the tumble design: which term and its harmonic order.
struct Term {
  enum Kind { constant, cosine, sine, output_axis } kind;
  int order = 0;
};

using Geometry = detail::TumbleGeometry;

std::string axis_label(Axis axis) { return std::string("axis ") + name_of(axis); }

// Harmonic k as Re and Im of (a_i + j a_p)^k: exactly cos(k theta) and sin(k theta) on the
// unit circle, and for k = 1 exactly a_i and a_p when a tilted plane makes the circle smaller,
// so that the linear terms stay the physical model wherever gravity comes from.
double regressor(const Term& t, const Geometry& g, std::size_t row) {
  switch (t.kind) {
    case Term::constant:
      return 1.0;
    case Term::cosine:
      return std::pow(std::complex<double>(g.a_i[row], g.a_p[row]), t.order).real();
    case Term::sine:
      return std::pow(std::complex<double>(g.a_i[row], g.a_p[row]), t.order).imag();
    case Term::output_axis:
      return g.a_o[row];
  }
  return 0;
}

Eigen::MatrixXd design_of(const std::vector<Term>& terms, const Geometry& g) {
  Eigen::MatrixXd x(static_cast<Eigen::Index>(g.theta_rad.size()),
                    static_cast<Eigen::Index>(terms.size()));
  for (std::size_t r = 0; r < g.theta_rad.size(); ++r)
    for (std::size_t c = 0; c < terms.size(); ++c)
      x(Eigen::Index(r), Eigen::Index(c)) = regressor(terms[c], g, r);
  return x;
}

// The physical parameters as functions of the regression coefficients (calibration-models.md
// section 2). Order: K1, K0, bias_v, K2, K3, d_p, K_ip, d_o; NaN where the term is absent.
struct Slots {
  int a0 = -1, a1 = -1, b1 = -1, a2 = -1, b2 = -1, a3 = -1, c_o = -1;
};
constexpr int parameter_count = 8;

Eigen::VectorXd parameters_of(const Eigen::VectorXd& c, const Slots& s) {
  const auto at = [&](int slot) { return slot >= 0 ? c(slot) : 0.0; };
  const double nan = std::numeric_limits<double>::quiet_NaN();
  Eigen::VectorXd p(parameter_count);
  const double k1 = at(s.a1) - 3.0 * at(s.a3);
  p(0) = k1;
  p(1) = (at(s.a0) - at(s.a2)) / k1;
  p(2) = at(s.a0) - at(s.a2);
  p(3) = s.a2 >= 0 ? 2.0 * at(s.a2) / k1 : nan;
  p(4) = s.a3 >= 0 ? 4.0 * at(s.a3) / k1 : nan;
  p(5) = s.b1 >= 0 ? at(s.b1) / k1 : nan;
  p(6) = s.b2 >= 0 ? 2.0 * at(s.b2) / k1 : nan;
  p(7) = s.c_o >= 0 ? at(s.c_o) / k1 : nan;
  return p;
}

std::optional<double> present(double v) {
  return std::isnan(v) ? std::nullopt : std::optional<double>(v);
}

}  // namespace

TumbleFit fit_tumble(std::span<const Position> positions, Axis axis, const TumbleOptions& options) {
  const std::string label = axis_label(axis);
  if (options.harmonics < 1)
    throw CalibrationError(label +
                           ": the tumble fit needs at least the first harmonic (harmonics >= 1)");

  std::vector<const Position*> used;
  bool any_force = false, any_angle_only = false;
  for (const Position& p : positions) {
    if (p.axis_under_test != axis || !p.has_output(axis)) continue;
    if (!p.specific_force_g && !p.angle_deg) continue;
    used.push_back(&p);
    (p.specific_force_g ? any_force : any_angle_only) = true;
  }
  if (used.empty())
    throw CalibrationError(label +
                           ": no position with this axis under test, an angle and its output");
  if (any_force && any_angle_only)
    throw CalibrationError(label +
                           ": some positions give the specific force and others only an angle; "
                           "give f_x_g, f_y_g, f_z_g on every row of the axis or on none");

  const Geometry g = detail::tumble_geometry(used, axis);
  const std::size_t n = used.size();
  {
    bool one_angle = true;
    for (double t : g.theta_rad)
      if (std::fabs(std::remainder(t - g.theta_rad.front(), 2 * std::numbers::pi)) > 1e-9)
        one_angle = false;
    if (one_angle)
      throw CalibrationError(
          label + ": all " + std::to_string(n) +
          " positions are at one angle: a tumble needs the axis turned through gravity");
  }
  if (n < 3)
    throw CalibrationError(
        label + ": " + std::to_string(n) +
        " positions are fewer than the tumble fit needs (2 parameters + 1 degree of freedom)");

  // Terms are taken in order of physical importance; one the data cannot separate from those
  // already in, or that would leave no degree of freedom, stays out and its parameter null.
  std::vector<Term> candidates{{Term::constant, 0}, {Term::cosine, 1}, {Term::sine, 1}};
  for (int k = 2; k <= options.harmonics; ++k) {
    candidates.push_back({Term::cosine, k});
    candidates.push_back({Term::sine, k});
  }
  // d_o is observable only where the output-axis component really varies: rounding noise of
  // a planar tumble (1e-17 g) would otherwise pass the rank test once normalised.
  if (!g.a_o.empty()) {
    const auto [lo, hi] = std::minmax_element(g.a_o.begin(), g.a_o.end());
    if (*hi - *lo > 1e-3) candidates.push_back({Term::output_axis, 0});
  }

  std::vector<Term> terms;
  for (std::size_t c = 0; c < candidates.size(); ++c) {
    std::vector<Term> trial = terms;
    trial.push_back(candidates[c]);
    const bool required = c < 2;
    const bool room = trial.size() < n;
    const bool separable =
        room && detail::column_conditioning(design_of(trial, g)) > detail::rank_tolerance;
    if (separable) {
      terms = std::move(trial);
    } else if (required) {
      throw CalibrationError(
          label + ": the angles do not determine the scale factor (degenerate geometry: " +
          std::to_string(n) + " positions)");
    }
  }

  const Eigen::MatrixXd x = design_of(terms, g);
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

  Slots slots;
  for (std::size_t c = 0; c < terms.size(); ++c) {
    const Term& t = terms[c];
    const int i = static_cast<int>(c);
    const double v = lin.coefficients(i);
    if (t.kind == Term::constant) {
      slots.a0 = i;
      fit.harmonic_a_v[0] = v;
    }
    if (t.kind == Term::cosine) {
      fit.harmonic_a_v[std::size_t(t.order)] = v;
      if (t.order == 1) slots.a1 = i;
      if (t.order == 2) slots.a2 = i;
      if (t.order == 3) slots.a3 = i;
    }
    if (t.kind == Term::sine) {
      fit.harmonic_b_v[std::size_t(t.order)] = v;
      if (t.order == 1) slots.b1 = i;
      if (t.order == 2) slots.b2 = i;
    }
    if (t.kind == Term::output_axis) slots.c_o = i;
  }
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
  for (std::size_t r = 0; r < n; ++r) {
    fit.angle_deg.push_back(g.theta_rad[r] * deg_per_rad);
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
