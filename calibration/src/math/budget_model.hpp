// Internal: what the tumble budget's propagation and its Monte Carlo share: the sweep refitted
// on its own design, a reproducible generator, the inputs' statistics, and the budgeted
// parameters.
#pragma once

#include <Eigen/Dense>
#include <cmath>
#include <cstdint>
#include <limits>
#include <numbers>
#include <random>
#include <span>
#include <vector>

#include "calbench/calibration/uncertainty.hpp"
#include "tumble_design.hpp"

namespace calbench::calibration::detail {

constexpr double rad_per_deg = std::numbers::pi / 180.0;

// A reproducible generator: mt19937_64 is specified by the standard; the uniform and normal
// transforms are done here so that a seed gives one stream with any standard library.
class Random {
 public:
  explicit Random(std::uint64_t seed) : engine_(seed) {}
  double uniform() { return double(engine_() >> 11) * 0x1.0p-53; }
  double symmetric(double half_width) { return half_width * (2 * uniform() - 1); }
  double normal() {
    if (has_spare_) {
      has_spare_ = false;
      return spare_;
    }
    double u1 = uniform();
    while (u1 <= 0) u1 = uniform();
    const double u2 = uniform();
    const double radius = std::sqrt(-2 * std::log(u1));
    spare_ = radius * std::sin(2 * std::numbers::pi * u2);
    has_spare_ = true;
    return radius * std::cos(2 * std::numbers::pi * u2);
  }
  double chi_square(double dof) {
    const int n = int(std::round(dof));
    if (n >= 30) {
      // Wilson-Hilferty: (chi2 / nu)^(1/3) is close to normal; exact enough for nu >= 30 and
      // one normal draw instead of nu.
      const double c = 2.0 / (9.0 * n);
      const double w = 1 - c + std::sqrt(c) * normal();
      return n * w * w * w;
    }
    // chi2(n) = 2 Gamma(n / 2), by Marsaglia and Tsang (ACM TOMS 26, 2000): about one normal
    // and one uniform per draw, where the sum of n squared normals took n (the budget's
    // coverage factor draws 10^4 of them per parameter).
    return 2 * gamma(0.5 * n);
  }
  double gamma(double shape) {
    if (shape < 1) {
      double u = uniform();
      while (u <= 0) u = uniform();
      return gamma(shape + 1) * std::pow(u, 1 / shape);
    }
    const double d = shape - 1.0 / 3.0, c = 1 / std::sqrt(9 * d);
    for (;;) {
      const double x = normal(), v0 = 1 + c * x;
      if (v0 <= 0) continue;
      const double v = v0 * v0 * v0;
      const double u = uniform();
      if (u < 1 - 0.0331 * x * x * x * x) return d * v;
      if (u > 0 && std::log(u) < 0.5 * x * x + d * (1 - v + std::log(v))) return d * v;
    }
  }
  // A draw of an input given as a distribution of half-width (or standard uncertainty).
  double draw(Distribution d, double half_width_or_u) {
    switch (d) {
      case Distribution::rectangular:
        return symmetric(half_width_or_u);
      case Distribution::triangular:
        return half_width_or_u * (uniform() - uniform());
      case Distribution::normal:
      case Distribution::student_t:
        return half_width_or_u * normal();
    }
    return 0;
  }

 private:
  std::mt19937_64 engine_;
  bool has_spare_ = false;
  double spare_ = 0;
};

// Up to this many positions in a sweep (points in a campaign), MonteCarloMethod::automatic
// draws every position (refits every point) in each trial: cheap there, and exact.
inline constexpr std::size_t per_position_at_most = 256;

// One draw of every input acting on the outputs of a sweep.
struct Perturbation {
  double gain = 0;      // relative
  double offset_v = 0;  // volts
  double tilt_rad = 0;  // of the rotation axis from horizontal
  double cross_axis_v_per_g = std::numeric_limits<double>::quiet_NaN();  // NaN: the refit's
  double linearity_even_v = 0;  // the meter's linearity: amplitudes of P2 and P3 over the span
  double linearity_odd_v = 0;
  std::vector<double> angle_rad;  // per position
  std::vector<double> extra_v;    // per position: resolution, noise adder, Type A noise
};

// The sweep refitted on its own design: what the fit is as a function of the outputs.
struct Refit {
  detail::TumbleDesign design;
  Eigen::MatrixXd projection;  // coefficients = projection * y
  Eigen::VectorXd coefficients;
  Eigen::MatrixXd jacobian;            // d parameters / d coefficients, at the fit
  std::vector<Eigen::Vector3d> frame;  // per position (a_i, a_p, a_o)
  std::vector<double> readings;        // per position
  // The channel's response to the rotation axis (V/g: K1 times the cross-axis sensitivity) where
  // the design has no a_o term: how a tilt's sin(beta) reaches the output.
  double cross_axis_v_per_g = 0;
  double span_mid_v = 0, span_half_v = 1;  // of the nominal outputs, for the linearity's shape

  double model(const Eigen::Vector3d& v) const {
    return detail::model_at(design.terms, coefficients, v(0), v(1), v(2));
  }
  // The meter's deviation from a straight line at reading y: Legendre P2 and P3 over the span.
  double linearity(double y, const Perturbation& p) const {
    if (p.linearity_even_v == 0 && p.linearity_odd_v == 0) return 0;
    const double x = (y - span_mid_v) / span_half_v;
    return p.linearity_even_v * 0.5 * (3 * x * x - 1) +
           p.linearity_odd_v * 0.5 * x * (5 * x * x - 3);
  }
  Eigen::VectorXd parameters(const Eigen::VectorXd& y) const {
    return detail::parameters_of(projection * y, design.slots);
  }
  Eigen::VectorXd outputs(const Perturbation& p) const {
    Eigen::VectorXd y(Eigen::Index(frame.size()));
    const double cb = std::cos(p.tilt_rad), sb = std::sin(p.tilt_rad);
    for (std::size_t r = 0; r < frame.size(); ++r) {
      Eigen::Vector3d v = frame[r];
      if (!p.angle_rad.empty() && p.angle_rad[r] != 0) {
        const double c = std::cos(p.angle_rad[r]), s = std::sin(p.angle_rad[r]);
        v = Eigen::Vector3d(c * v(0) - s * v(1), s * v(0) + c * v(1), v(2));
      }
      // A tilted rotation axis: the in-plane part of gravity shrinks by cos(beta) and a constant
      // sin(beta) appears along the rotation axis (the output axis of the tumble).
      v = Eigen::Vector3d(cb * v(0), cb * v(1), v(2) + sb);
      const double cross =
          std::isnan(p.cross_axis_v_per_g) ? cross_axis_v_per_g : p.cross_axis_v_per_g;
      const double sensor = model(v) + cross * sb;
      double e = (1 + p.gain) * sensor + p.offset_v + linearity(sensor, p);
      if (!p.extra_v.empty()) e += p.extra_v[r];
      y(Eigen::Index(r)) = e;
    }
    return y;
  }
};

// The sweep's fit refitted on its design.
Refit make_refit(const TumbleFit& fit, std::span<const Position> positions);

struct Budgeted {
  int index;  // into parameters_of's vector
  const char* key;
  const char* unit;
};
inline constexpr Budgeted budgeted[] = {{0, "scale_factor_v_per_g", "V/g"},
                                        {2, "bias_v", "V"},
                                        {1, "bias_g", "g"},
                                        {3, "k2_g_per_g2", "g/g^2"},
                                        {5, "misalignment_p_rad", "rad"}};

// u to 2 significant digits is c x 10^l; the numerical tolerance is half of 10^l (JCGM 101 7.9.2).
double numerical_tolerance(double u);

// The Type A statistics of a sweep: the fit's residual scatter (nu = N - p) and the pooled
// scatter within positions.
struct TypeAScatter {
  double dof_fit = 0;
  double s_fit = 0;
  double pooled_dof = 0;
  double s_pooled = 0;
};

// The Type B inputs in the units the budget draws them in.
struct TypeBBounds {
  DcAccuracy accuracy;
  MeterErrorTerms meter;  // u_gain and u_offset below are its
  double u_gain = 0;
  double u_offset = 0;
  double adder_v = 0;       // the meter's noise adder (half-width)
  double resolution_v = 0;  // one digit
  double u_resolution = 0;
  double tilt_bound_rad = 0;
  double u_encoder = 0;
  double u_tolerance = 0;
  double u_repeat = 0;
  DcAccuracy linearity;
  double linearity_v = 0;           // the linearity bound at the largest reading (V)
  double autozero_off_v = 0;        // the autozero-off adder, a bound (0: autozero on)
  CrossAxisSensitivity cross_axis;  // value and u, relative to K1
  bool cross_axis_known = false;    // estimated or declared
  double delta_t = 0;               // the sensor's temperature against its reference
  double delta_t_eff = 0;           // with the temperature's uncertainty
};

// Monte Carlo (JCGM 101) of the budget `out` holds (its propagated terms made): each
// parameter's MonteCarloSummary, and whether any disagrees with the propagation.
void add_monte_carlo(TumbleBudget& out, const Refit& refit, const TypeAScatter& a,
                     const TypeBInputs& in, const TypeBBounds& b, const MonteCarloOptions& mc);

// Fills u_c, nu_eff (infinite above dof_bound), k (from the distribution of the sum where a
// term is not normal) and U; a contribution below 1e-9 of u_c (zero by construction, left by
// rounding) is exactly 0, its sensitivity too.
void combine(ParameterBudget& pb);
// The same in two halves, to the same bits: u_c, nu_eff and the t factor first, then k and U,
// drawing the coverage factor's distribution through `draws` (coverage_draws.hpp: the budgets
// of one model in turn share what their terms draw alike). A model's budget takes what its
// Monte Carlo needs between them.
class CoverageDraws;
void combine_standard(ParameterBudget& pb);
void combine_coverage(ParameterBudget& pb, CoverageDraws& draws);

// The Monte Carlo summary of one parameter's draws against its propagated budget.
MonteCarloSummary summarise(std::vector<double> draws, const ParameterBudget& pb);

// The meter's linearity bound (V) at the largest reading of a channel: the declared figures or
// the 34401A's.
double linearity_bound_v(const TypeBInputs& in, double largest_abs_v);

}  // namespace calbench::calibration::detail
