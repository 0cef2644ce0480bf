#include "tumble_design.hpp"

#include <algorithm>
#include <cmath>
#include <complex>
#include <numbers>
#include <optional>
#include <string>

#include "least_squares.hpp"

namespace calbench::calibration::detail {
namespace {

std::string axis_label(Axis axis) { return std::string("axis ") + name_of(axis); }

}  // namespace

// Harmonic k as Re and Im of (a_i + j a_p)^k: exactly cos(k theta) and sin(k theta) on the
// unit circle, and for k = 1 exactly a_i and a_p when a tilted plane makes the circle smaller,
// so that the linear terms stay the physical model wherever gravity comes from.
double regressor_at(const Term& t, double a_i, double a_p, double a_o) {
  switch (t.kind) {
    case Term::constant:
      return 1.0;
    case Term::cosine:
      return std::pow(std::complex<double>(a_i, a_p), t.order).real();
    case Term::sine:
      return std::pow(std::complex<double>(a_i, a_p), t.order).imag();
    case Term::output_axis:
      return a_o;
  }
  return 0;
}

double model_at(const std::vector<Term>& terms, const Eigen::VectorXd& coefficients, double a_i,
                double a_p, double a_o) {
  double e = 0;
  std::optional<int> power_order;  // the order `power` holds
  std::complex<double> power;
  for (std::size_t c = 0; c < terms.size(); ++c) {
    const Term& t = terms[c];
    double r = 0;
    if (t.kind == Term::cosine || t.kind == Term::sine) {
      if (t.order != power_order) {
        power = std::pow(std::complex<double>(a_i, a_p), t.order);
        power_order = t.order;
      }
      r = t.kind == Term::cosine ? power.real() : power.imag();
    } else {
      r = regressor_at(t, a_i, a_p, a_o);
    }
    e += coefficients(Eigen::Index(c)) * r;
  }
  return e;
}

Eigen::MatrixXd design_of(const std::vector<Term>& terms, const TumbleGeometry& g) {
  Eigen::MatrixXd x(static_cast<Eigen::Index>(g.theta_rad.size()),
                    static_cast<Eigen::Index>(terms.size()));
  for (std::size_t r = 0; r < g.theta_rad.size(); ++r)
    for (std::size_t c = 0; c < terms.size(); ++c)
      x(Eigen::Index(r), Eigen::Index(c)) =
          regressor_at(terms[c], g.a_i[r], g.a_p[r], g.a_o.empty() ? 0.0 : g.a_o[r]);
  return x;
}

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

TumbleDesign tumble_design(std::span<const Position> positions, Axis axis, int harmonics) {
  const std::string label = axis_label(axis);
  if (harmonics < 1)
    throw CalibrationError(label +
                           ": the tumble fit needs at least the first harmonic (harmonics >= 1)");

  std::vector<const Position*> used;
  // Counted first so that the list the fit and its budget keep is allocated at its size.
  const auto tested = [&](const Position& p) {
    return p.axis_under_test == axis && p.has_output(axis) && (p.specific_force_g || p.angle_deg);
  };
  used.reserve(std::size_t(std::count_if(positions.begin(), positions.end(), tested)));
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

  TumbleDesign design;
  design.geometry = tumble_geometry(used, axis);
  const TumbleGeometry& g = design.geometry;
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
  for (int k = 2; k <= harmonics; ++k) {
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
    const bool separable = room && column_conditioning(design_of(trial, g)) > rank_tolerance;
    if (separable) {
      terms = std::move(trial);
    } else if (required) {
      throw CalibrationError(
          label + ": the angles do not determine the scale factor (degenerate geometry: " +
          std::to_string(n) + " positions)");
    }
  }

  design.used = std::move(used);
  design.terms = terms;
  design.x = design_of(terms, g);
  for (std::size_t c = 0; c < terms.size(); ++c) {
    const Term& t = terms[c];
    const int i = static_cast<int>(c);
    if (t.kind == Term::constant) design.slots.a0 = i;
    if (t.kind == Term::cosine && t.order == 1) design.slots.a1 = i;
    if (t.kind == Term::cosine && t.order == 2) design.slots.a2 = i;
    if (t.kind == Term::cosine && t.order == 3) design.slots.a3 = i;
    if (t.kind == Term::sine && t.order == 1) design.slots.b1 = i;
    if (t.kind == Term::sine && t.order == 2) design.slots.b2 = i;
    if (t.kind == Term::output_axis) design.slots.c_o = i;
  }
  return design;
}

}  // namespace calbench::calibration::detail
