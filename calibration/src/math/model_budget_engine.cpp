#include "model_budget_engine.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>

#include "budget_model.hpp"
#include "coverage_draws.hpp"

namespace calbench::calibration::detail {
namespace {

constexpr const char* channel_names[] = {"u_x", "u_y", "u_z"};

// The range a 34401A autoranges to for |reading| up to v: the smallest holding it with the
// 20 % overrange.
double autorange_for(double v) {
  for (double r : {0.1, 1.0, 10.0, 100.0})
    if (std::fabs(v) <= 1.2 * r) return r;
  return 1000.0;
}

// The positions of one channel read on one range: one meter calibration, one gain and offset
// error, one linearity shape.
struct MeterGroup {
  int channel = 0;
  double range_v = 10;
  std::vector<int> points;
  double u_gain = 0, u_offset = 0, linearity_v = 0, autozero_v = 0;
  Distribution gain_offset_distribution = Distribution::rectangular;
  std::string meter_source;  // of the gain and offset (meter_error_terms)
  double resolution_v = 0, adder_v = 0;
  double mid_v = 0, half_v = 1;
  std::string label;
};

// One draw (or one perturbation) of the inputs.
struct Draw {
  std::vector<double> gain, offset, even, odd;  // per group
  double tilt_rad = 0;
  Eigen::MatrixXd extra_v;  // points x 3; empty: none
};

std::string text(const char* pattern, double a, double b = 0, const char* s = "") {
  char buffer[512];
  std::snprintf(buffer, sizeof buffer, pattern, a, b, s);
  return buffer;
}

class Engine {
 public:
  Engine(const ModelProblem& p, const TypeBInputs& in) : p_(p), in_(in) {
    const DcAccuracy lin = in.meter_linearity.value_or(hp34401a_dc_linearity());
    for (int c = 0; c < 3; ++c) {
      if (!p.channels[std::size_t(c)]) continue;
      for (int r = 0; r < int(p.points.size()); ++r) {
        const double y = p.outputs(r, c);
        const double range = in.meter_autorange ? autorange_for(y) : in.meter_range_v;
        auto g = std::find_if(groups_.begin(), groups_.end(), [&](const MeterGroup& m) {
          return m.channel == c && m.range_v == range;
        });
        if (g == groups_.end()) {
          groups_.push_back({});
          g = groups_.end() - 1;
          g->channel = c;
          g->range_v = range;
        }
        g->points.push_back(r);
      }
    }
    for (MeterGroup& g : groups_) {
      const MeterErrorTerms terms = meter_error_terms(in, g.range_v);
      g.u_gain = terms.u_gain;
      g.u_offset = terms.u_offset;
      g.gain_offset_distribution = terms.distribution;
      g.meter_source = terms.source;
      double lo = 1e300, hi = -1e300, largest = 0;
      for (int r : g.points) {
        const double y = p.outputs(r, g.channel);
        lo = std::min(lo, y);
        hi = std::max(hi, y);
        largest = std::max(largest, std::fabs(y));
      }
      g.mid_v = 0.5 * (lo + hi);
      g.half_v = std::max(1e-12, 0.5 * (hi - lo));
      g.linearity_v = lin.reading_fraction * largest + lin.range_fraction * g.range_v;
      if (!in.meter_accuracy) {
        g.resolution_v = hp34401a_resolution_v(g.range_v, in.meter_nplc);
        g.adder_v = hp34401a_noise_adder_v(g.range_v, in.meter_nplc);
        if (!in.meter_autozero) g.autozero_v = hp34401a_autozero_off_v(g.range_v);
      }
      g.label = std::string(channel_names[g.channel]) + ", " + text("%g V range", g.range_v);
    }
    p0_ = p.estimate(p.outputs);
    model_at_level_ = p.estimate(model_outputs(0.0));
    const double bound = in.levelling_bound_deg * 3.14159265358979323846 / 180.0;
    if (bound > 0)
      for (std::size_t j = 0; j < tilt_nodes_.size(); ++j) {
        tilt_nodes_[j] = bound * std::cos((2.0 * double(j) + 1) * 3.14159265358979323846 /
                                          (2.0 * double(tilt_nodes_.size())));
        tilt_values_[j] = tilt_effect(tilt_nodes_[j]);
      }
  }

  // What a tilt beta of the rotation axis does to the quantities: the model refitted on the
  // fitted sensor's outputs at the nominal forces tilted by beta, less the same untilted. The
  // measured outputs already hold the campaign's own tilt beta_0, unknown: a tilt added to
  // them would give the slope at beta_0 (the cross term beta_0 beta, first order in beta, of
  // gravity's norm), where the error is the model's change from a level stage.
  Eigen::VectorXd tilt_effect(double beta) const {
    return p_.estimate(model_outputs(beta)) - model_at_level_;
  }

  // tilt_effect interpolated on Chebyshev nodes of the levelling bound (the Monte Carlo's draws).
  Eigen::VectorXd tilt_effect_interpolated(double beta) const {
    Eigen::VectorXd sum = Eigen::VectorXd::Zero(p0_.size());
    for (std::size_t j = 0; j < tilt_nodes_.size(); ++j) {
      double weight = 1;
      for (std::size_t m = 0; m < tilt_nodes_.size(); ++m)
        if (m != j) weight *= (beta - tilt_nodes_[m]) / (tilt_nodes_[j] - tilt_nodes_[m]);
      sum += weight * tilt_values_[j];
    }
    return sum;
  }

  const std::vector<MeterGroup>& groups() const { return groups_; }
  const Eigen::VectorXd& nominal() const { return p0_; }

  Draw empty() const {
    Draw d;
    d.gain.assign(groups_.size(), 0.0);
    d.offset = d.even = d.odd = d.gain;
    return d;
  }

  // The fitted sensor's outputs at the nominal forces with the rotation axis tilted by beta
  // (the measured ones where a position has no force known).
  Eigen::MatrixXd model_outputs(double beta) const {
    Eigen::MatrixXd y = p_.outputs;
    const double cb = std::cos(beta), sb = std::sin(beta);
    for (std::size_t r = 0; r < p_.points.size(); ++r) {
      const CampaignPoint& pt = p_.points[r];
      if (pt.force.squaredNorm() == 0) continue;
      const Eigen::Vector3d v = p_.response(cb * pt.force + sb * pt.axis);
      for (int c = 0; c < 3; ++c)
        if (p_.channels[std::size_t(c)]) y(Eigen::Index(r), c) = v(c);
    }
    return y;
  }

  // The measured outputs with the draw's meter and extra errors (its tilt: tilt_effect; the
  // angles' errors enter through the output Jacobian, add_model_monte_carlo).
  Eigen::MatrixXd outputs(const Draw& d) const {
    Eigen::MatrixXd y = p_.outputs;
    for (std::size_t gi = 0; gi < groups_.size(); ++gi) {
      const MeterGroup& g = groups_[gi];
      for (int r : g.points) {
        double& v = y(r, g.channel);
        const double x = (v - g.mid_v) / g.half_v;
        v = (1 + d.gain[gi]) * v + d.offset[gi] + d.even[gi] * 0.5 * (3 * x * x - 1) +
            d.odd[gi] * 0.5 * x * (5 * x * x - 3);
      }
    }
    if (d.extra_v.size() > 0) y += d.extra_v;
    return y;
  }

  Eigen::VectorXd estimate(const Draw& d) const {
    Eigen::VectorXd q = p_.estimate(outputs(d));
    if (d.tilt_rad != 0) q += tilt_effect(d.tilt_rad);
    return q;
  }
  // The same with the tilt's effect interpolated (the Monte Carlo's trials).
  Eigen::VectorXd estimate_interpolated(const Draw& d) const {
    Eigen::VectorXd q = p_.estimate(outputs(d));
    if (d.tilt_rad != 0) q += tilt_effect_interpolated(d.tilt_rad);
    return q;
  }

  // d quantities / d output of (point r, channel c), column r * 3 + c.
  Eigen::MatrixXd output_jacobian() const {
    if (p_.output_jacobian) return p_.output_jacobian();
    const auto n = Eigen::Index(p_.points.size());
    Eigen::MatrixXd j = Eigen::MatrixXd::Zero(p0_.size(), 3 * n);
    for (Eigen::Index r = 0; r < n; ++r)
      for (int c = 0; c < 3; ++c) {
        if (!p_.channels[std::size_t(c)]) continue;
        const double h = 1e-6 * std::max(1.0, std::fabs(p_.outputs(r, c)));
        Eigen::MatrixXd up = p_.outputs, down = p_.outputs;
        up(r, c) += h;
        down(r, c) -= h;
        j.col(3 * r + c) = (p_.estimate(up) - p_.estimate(down)) / (2 * h);
      }
    return j;
  }

  // d output of point r / d its angle (3 channels).
  Eigen::Vector3d angle_slope(std::size_t r) const {
    const CampaignPoint& pt = p_.points[r];
    const double h = 1e-6;
    return (p_.response(Eigen::AngleAxisd(h, pt.axis) * pt.force) -
            p_.response(Eigen::AngleAxisd(-h, pt.axis) * pt.force)) /
           (2 * h);
  }

 private:
  const ModelProblem& p_;
  const TypeBInputs& in_;
  std::vector<MeterGroup> groups_;
  Eigen::VectorXd p0_;
  Eigen::VectorXd model_at_level_;
  std::array<double, 5> tilt_nodes_{};
  std::array<Eigen::VectorXd, 5> tilt_values_;
};

// d quantities / d outputs at the fit, one point's three columns at a time: from the model's
// closed form per point where it has one (nothing held that grows with the campaign), else
// columns of the whole matrix (the model's own, or the estimate's central differences).
class OutputJacobian {
 public:
  OutputJacobian(const ModelProblem& p, const Engine& e) : p_(p) {
    if (!p.output_jacobian_at) whole_ = e.output_jacobian();
  }
  // Point r's columns (quantities x 3, column c: channel c); valid until the next call.
  Eigen::Ref<const Eigen::MatrixXd> at(std::size_t r) {
    if (!p_.output_jacobian_at) return whole_.middleCols(3 * Eigen::Index(r), 3);
    p_.output_jacobian_at(r, columns_);
    return columns_;
  }
  // Frees the whole matrix, where one is held (before the Monte Carlo's trials).
  void release() { whole_ = Eigen::MatrixXd(); }

 private:
  const ModelProblem& p_;
  Eigen::MatrixXd whole_;
  Eigen::MatrixXd columns_;
};

// The rows every quantity gets for one input.
class Rows {
 public:
  Rows(const Engine& e, std::vector<ParameterBudget>& budgets) : e_(e), b_(budgets) {}

  // A systematic input of standard uncertainty u set by `apply` on a draw: central differences
  // give c and the curvature's second-order term (GUM 5.1.2).
  template <typename Apply>
  void systematic(const std::string& source, Distribution d, double u, const std::string& unit,
                  const std::string& note, Apply&& apply) {
    if (!(u > 0)) return;
    Draw up = e_.empty(), down = e_.empty();
    apply(up, u);
    apply(down, -u);
    const Eigen::VectorXd pu = e_.estimate(up), pd = e_.estimate(down);
    for (std::size_t k = 0; k < b_.size(); ++k) {
      const auto i = Eigen::Index(k);
      const double c = (pu(i) - pd(i)) / (2 * u);
      const double c2 = (pu(i) - 2 * e_.nominal()(i) + pd(i)) / (u * u);
      b_[k].contributions.push_back({source, "B", d, u, unit, c,
                                     std::sqrt(c * c * u * u + 0.5 * c2 * c2 * u * u * u * u),
                                     infinite_dof, true, note});
    }
  }

  // An input independent between points: `weights(r, w)` sets w(k) to d quantity k / d input at
  // r per unit u, `u_at(r)` is the input's u there. One pass over the points (each point's
  // weights are made once), every quantity's sums in the points' order.
  template <typename Weights, typename UAt>
  void per_point(const std::string& source, const std::string& kind, Distribution d, double u,
                 const std::string& unit, double dof, const std::string& note, bool in_type_a,
                 std::size_t points, Weights&& weights, UAt&& u_at) {
    if (!(u > 0)) return;
    std::vector<double> sum(b_.size(), 0.0), c2(b_.size(), 0.0);
    Eigen::VectorXd w(Eigen::Index(b_.size()));
    for (std::size_t r = 0; r < points; ++r) {
      weights(r, w);
      const double u_r = u_at(r);
      for (std::size_t k = 0; k < b_.size(); ++k) {
        const double c = w(Eigen::Index(k));
        sum[k] += c * c * u_r * u_r;
        c2[k] += c * c;
      }
    }
    for (std::size_t k = 0; k < b_.size(); ++k) {
      BudgetContribution row{source, kind,       d,   u, unit, std::sqrt(c2[k]), std::sqrt(sum[k]),
                             dof,    !in_type_a, note};
      if (in_type_a) {
        row.in_type_a = true;
        row.note = "in Type A: " + note;
      }
      b_[k].contributions.push_back(row);
    }
  }

 private:
  const Engine& e_;
  std::vector<ParameterBudget>& b_;
};

void add_meter_rows(Rows& rows, const Engine& e, const ModelProblem& p, const TypeBInputs& in,
                    OutputJacobian& jac) {
  const std::string interval(name_of(in.meter_interval));
  for (std::size_t gi = 0; gi < e.groups().size(); ++gi) {
    const MeterGroup& g = e.groups()[gi];
    const bool certificate = g.gain_offset_distribution == Distribution::normal;
    rows.systematic("meter gain, " + g.label + " (" + g.meter_source +
                        (certificate ? std::string(")") : ", " + interval + ")"),
                    g.gain_offset_distribution, g.u_gain, "1 (relative)",
                    "one error for the campaign per meter and range",
                    [&](Draw& d, double v) { d.gain[gi] = v; });
    rows.systematic(
        "meter offset, " + g.label + " (" + (certificate ? g.meter_source : interval) + ")",
        g.gain_offset_distribution, g.u_offset, "V",
        "one error for the campaign per meter and range",
        [&](Draw& d, double v) { d.offset[gi] = v; });
    const double u_shape = 0.5 * g.linearity_v / std::sqrt(3.0);
    rows.systematic("meter linearity, even shape, " + g.label, Distribution::rectangular, u_shape,
                    "V", "Legendre P2 over the readings' span, half the linearity bound",
                    [&](Draw& d, double v) { d.even[gi] = v; });
    rows.systematic("meter linearity, odd shape, " + g.label, Distribution::rectangular, u_shape,
                    "V", "Legendre P3 over the readings' span, half the linearity bound",
                    [&](Draw& d, double v) { d.odd[gi] = v; });
    rows.systematic("meter autozero off, " + g.label, Distribution::rectangular,
                    g.autozero_v / std::sqrt(3.0), "V",
                    "0.0002 % of range + 5 uV: stated within 10 minutes of the last zero and at "
                    "Tcal +/- 1 deg C only; beyond, it cannot be stated from the specifications",
                    [&](Draw& d, double v) { d.offset[gi] = v; });
    const auto in_group = [&](std::size_t i, Eigen::VectorXd& w) {
      w = jac.at(std::size_t(g.points[i])).col(g.channel);
    };
    rows.per_point("meter resolution, " + g.label, "B", Distribution::rectangular,
                   0.5 * g.resolution_v / std::sqrt(3.0), "V", infinite_dof,
                   "half a digit, per position", p.type_a_holds_angles, g.points.size(), in_group,
                   [&](std::size_t) { return 0.5 * g.resolution_v / std::sqrt(3.0); });
    rows.per_point(
        "meter noise adder, " + g.label, "B", Distribution::rectangular, g.adder_v / std::sqrt(3.0),
        "V per reading", infinite_dof, "the readings' noise, which the Type A term measures", true,
        g.points.size(), in_group, [&](std::size_t i) {
          return g.adder_v / std::sqrt(3.0) /
                 std::sqrt(std::max(
                     1.0, p.points[std::size_t(g.points[i])].readings[std::size_t(g.channel)]));
        });
  }
}

// A centred normal vector of covariance C, drawn as C^(1/2) z (the principal root).
Eigen::MatrixXd normal_factor(const Eigen::MatrixXd& covariance) {
  const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(covariance);
  const Eigen::VectorXd root = eigen.eigenvalues().cwiseMax(0.0).cwiseSqrt();
  return eigen.eigenvectors() * root.asDiagonal() * eigen.eigenvectors().transpose();
}

// How far a meter group's errors reach in a draw: gain, offset (with the autozero's), the P2 and
// P3 amplitudes; four standard uncertainties of a normal one.
std::array<double, 4> meter_error_bounds(const MeterGroup& g) {
  const auto bound = [&](double u) {
    return g.gain_offset_distribution == Distribution::normal ? 4 * u : std::sqrt(3.0) * u;
  };
  return {bound(g.u_gain), bound(g.u_offset) + g.autozero_v, 0.5 * g.linearity_v,
          0.5 * g.linearity_v};
}

// Sets one meter error of draw `d` (group gi, input 0-3 as meter_error_bounds) to `value`.
void set_meter_error(Draw& d, std::size_t gi, int input, double value) {
  std::vector<double>* const of[4] = {&d.gain, &d.offset, &d.even, &d.odd};
  (*of[input])[gi] = value;
}

// The draw with that one meter error alone.
Draw with_meter_error(const Engine& e, std::size_t gi, int input, double value) {
  Draw d = e.empty();
  set_meter_error(d, gi, input, value);
  return d;
}

// The meters' errors of a trial as the sum of their effects: per meter group, the quantities'
// change per unit gain, offset, P2 and P3 amplitude, the secant of the refits at the error's two
// bounds (no derivative of the outputs: the paper constants read a sweep's peaks). A trial then
// costs the quantities' size per group instead of a refit of every point.
class MeterResponse {
 public:
  explicit MeterResponse(const Engine& e) {
    for (std::size_t gi = 0; gi < e.groups().size(); ++gi) {
      const std::array<double, 4> bounds = meter_error_bounds(e.groups()[gi]);
      std::array<Eigen::VectorXd, 4> per_unit;
      for (int input = 0; input < 4; ++input) {
        const double b = bounds[std::size_t(input)];
        per_unit[std::size_t(input)] =
            b > 0 ? Eigen::VectorXd((e.estimate_interpolated(with_meter_error(e, gi, input, b)) -
                                     e.estimate_interpolated(with_meter_error(e, gi, input, -b))) /
                                    (2 * b))
                  : Eigen::VectorXd(Eigen::VectorXd::Zero(e.nominal().size()));
      }
      per_group_.push_back(std::move(per_unit));
    }
  }
  // The quantities of draw `d`: the nominal ones, its meters' errors' change and its tilt's.
  Eigen::VectorXd estimate(const Engine& e, const Draw& d) const {
    Eigen::VectorXd q = e.nominal();
    for (std::size_t gi = 0; gi < per_group_.size(); ++gi) {
      const std::array<Eigen::VectorXd, 4>& u = per_group_[gi];
      q += d.gain[gi] * u[0] + d.offset[gi] * u[1] + d.even[gi] * u[2] + d.odd[gi] * u[3];
    }
    if (d.tilt_rad != 0) q += e.tilt_effect_interpolated(d.tilt_rad);
    return q;
  }

 private:
  std::vector<std::array<Eigen::VectorXd, 4>> per_group_;
};

// Whether the meters' errors may be summed so: each error alone at both its bounds and half way
// (the secant hides an odd curvature at the bounds, not between them), and all errors at once at
// their bounds with one sign, the other and alternating between groups (the errors' products,
// a kink between two groups): the refit and the sum differ by less than a tenth of the
// numerical tolerance of every quantity's u.
bool meter_errors_are_linear(const Engine& e, const MeterResponse& linear,
                             const std::vector<ParameterBudget>& budgets) {
  std::vector<Draw> draws;
  std::array<Draw, 3> corners{e.empty(), e.empty(), e.empty()};  // +, -, alternating
  for (std::size_t gi = 0; gi < e.groups().size(); ++gi) {
    const std::array<double, 4> bounds = meter_error_bounds(e.groups()[gi]);
    for (int input = 0; input < 4; ++input) {
      const double b = bounds[std::size_t(input)];
      for (const double at : {b, -b, 0.5 * b}) draws.push_back(with_meter_error(e, gi, input, at));
      const double signs[3] = {1.0, -1.0, gi % 2 == 0 ? 1.0 : -1.0};
      for (std::size_t c = 0; c < corners.size(); ++c)
        set_meter_error(corners[c], gi, input, signs[c] * b);
    }
  }
  for (Draw& corner : corners) draws.push_back(std::move(corner));
  for (const Draw& d : draws) {
    const Eigen::VectorXd refit = e.estimate_interpolated(d), through = linear.estimate(e, d);
    for (std::size_t k = 0; k < budgets.size(); ++k) {
      const double allowed = 0.1 * numerical_tolerance(budgets[k].combined_standard_uncertainty);
      if (!(std::fabs(refit(Eigen::Index(k)) - through(Eigen::Index(k))) <= allowed)) return false;
    }
  }
  return true;
}

// Monte Carlo (JCGM 101): the systematic inputs (the meters' gain, offset, linearity and
// autozero errors per channel and range, the tilt) drawn once per trial and the model refitted
// on the outputs they give; the inputs independent between positions (the Type A noise with
// its standard deviation drawn from the chi-square posterior, and where the Type A term does
// not hold them the resolution and the angles) enter as their sums through the model's Jacobian
// to the outputs, normal vectors of their exact covariance: exact for the paper's constants and
// the matrix models, which are linear in the outputs there, and to first order for the norm
// model. Each trial costs one refit and a few normal vectors of the quantities' size; above
// per_position_at_most points (MonteCarloMethod::automatic, as the tumble's budget) the meters'
// errors are summed through their effects (MeterResponse) instead of a refit where that is
// exact to a tenth of the numerical tolerance (meter_errors_are_linear), and always with
// through_estimator.
//
// In two halves: what the trials read is made first (it needs the budgets' u, not their k), so
// that the points, the Jacobian and, without a refit, the estimate's matrices are freed before
// the coverage factors' draws and the trials' own are made.
struct ModelMonteCarlo {
  std::array<Eigen::MatrixXd, 3> type_a;  // per channel: the Type A sums' normal factor
  Eigen::MatrixXd outside;                // the resolution's and the angles' sums', or empty
  std::optional<MeterResponse> linear;    // the meters' errors through their effects
};

ModelMonteCarlo prepare_model_monte_carlo(const Engine& e, ModelProblem& p, const TypeBInputs& in,
                                          const MonteCarloOptions& mc, OutputJacobian& jac,
                                          std::vector<Eigen::Vector3d>& slope,
                                          const std::vector<ParameterBudget>& budgets) {
  constexpr double rad = 3.14159265358979323846 / 180.0;
  const std::size_t n = p.points.size();
  const Eigen::Index q = e.nominal().size();
  ModelMonteCarlo m;
  for (int c = 0; c < 3; ++c) {
    Eigen::MatrixXd cov = Eigen::MatrixXd::Zero(q, q);
    const double sigma = p.type_a_sigma_v[std::size_t(c)];
    if (p.channels[std::size_t(c)] && sigma > 0)
      for (std::size_t r = 0; r < n; ++r) {
        const double per = p.type_a_per_reading ? p.points[r].readings[std::size_t(c)] : 1.0;
        const Eigen::VectorXd col = jac.at(r).col(c);
        cov += col * col.transpose() * (sigma * sigma / std::max(1.0, per));
      }
    m.type_a[std::size_t(c)] = normal_factor(cov);
  }
  Eigen::MatrixXd outside = Eigen::MatrixXd::Zero(q, q);
  if (!p.type_a_holds_angles) {
    const double u_angle2 = std::pow(0.5 * in.encoder_resolution_deg * rad, 2) / 3 +
                            std::pow(in.angle_tolerance_deg * rad, 2) / 3 +
                            std::pow(in.angle_repeatability_deg * rad, 2);
    for (std::size_t r = 0; r < n; ++r) {
      Eigen::VectorXd w = Eigen::VectorXd::Zero(q);
      const Eigen::Ref<const Eigen::MatrixXd> columns = jac.at(r);
      for (int c = 0; c < 3; ++c) w += columns.col(c) * slope[r](c);
      outside += w * w.transpose() * u_angle2;
    }
    for (const MeterGroup& g : e.groups())
      for (int r : g.points) {
        const Eigen::VectorXd col = jac.at(std::size_t(r)).col(g.channel);
        outside += col * col.transpose() * (g.resolution_v * g.resolution_v / 12);
      }
  }
  m.outside = normal_factor(outside);
  if (mc.method == MonteCarloMethod::through_estimator ||
      (mc.method == MonteCarloMethod::automatic && n > per_position_at_most)) {
    m.linear.emplace(e);
    if (mc.method == MonteCarloMethod::automatic && !meter_errors_are_linear(e, *m.linear, budgets))
      m.linear.reset();
  }
  // A trial reads the factors above, the tilt's nodes and either the outputs and the estimate
  // (a refit) or the meters' responses: the Jacobian and the rest of the points go (a new empty
  // vector: `= {}` keeps the capacity), and without a refit the outputs and what the estimate
  // holds go too.
  jac.release();
  slope = std::vector<Eigen::Vector3d>();
  p.points = std::vector<CampaignPoint>();
  p.response = nullptr;
  p.output_jacobian = nullptr;
  p.output_jacobian_at = nullptr;
  if (m.linear) {
    p.outputs = Eigen::MatrixXd();
    p.estimate = nullptr;
  }
  return m;
}

void add_model_monte_carlo(ModelBudget& out, const Engine& e, const ModelProblem& p,
                           const TypeBInputs& in, const MonteCarloOptions& mc,
                           const ModelMonteCarlo& m) {
  constexpr double rad = 3.14159265358979323846 / 180.0;
  const Eigen::Index q = e.nominal().size();
  std::vector<ParameterBudget>& budgets = out.parameters;
  Random random(mc.seed);
  std::vector<std::vector<double>> draws(budgets.size());
  const std::size_t trials = std::max<std::size_t>(mc.trials, 100);
  for (auto& v : draws) v.reserve(trials);
  Draw d = e.empty();
  Eigen::VectorXd z(q);
  for (std::size_t t = 0; t < trials; ++t) {
    for (std::size_t gi = 0; gi < e.groups().size(); ++gi) {
      const MeterGroup& g = e.groups()[gi];
      if (g.gain_offset_distribution == Distribution::normal) {
        d.gain[gi] = g.u_gain * random.normal();
        d.offset[gi] = g.u_offset * random.normal() + random.symmetric(g.autozero_v);
      } else {
        d.gain[gi] = random.symmetric(std::sqrt(3.0) * g.u_gain);
        d.offset[gi] =
            random.symmetric(std::sqrt(3.0) * g.u_offset) + random.symmetric(g.autozero_v);
      }
      d.even[gi] = random.symmetric(0.5 * g.linearity_v);
      d.odd[gi] = random.symmetric(0.5 * g.linearity_v);
    }
    d.tilt_rad = random.symmetric(in.levelling_bound_deg * rad);
    Eigen::VectorXd value = m.linear ? m.linear->estimate(e, d) : e.estimate_interpolated(d);
    for (int c = 0; c < 3; ++c) {
      const double s = p.type_a_sigma_v[std::size_t(c)], dof = p.type_a_dof[std::size_t(c)];
      if (!(s > 0)) continue;
      const double scale = dof > 0 ? std::sqrt(dof / random.chi_square(dof)) : 1.0;
      for (Eigen::Index i = 0; i < q; ++i) z(i) = random.normal();
      value += scale * (m.type_a[std::size_t(c)] * z);
    }
    if (!p.type_a_holds_angles) {
      for (Eigen::Index i = 0; i < q; ++i) z(i) = random.normal();
      value += m.outside * z;
    }
    for (std::size_t k = 0; k < budgets.size(); ++k) draws[k].push_back(value(Eigen::Index(k)));
  }
  for (std::size_t k = 0; k < budgets.size(); ++k) {
    budgets[k].monte_carlo = summarise(std::move(draws[k]), budgets[k]);
    if (!budgets[k].monte_carlo->agrees_with_lpu) out.monte_carlo_disagrees = true;
  }
}

}  // namespace

ModelBudget model_budget(ModelProblem&& p, const TypeBInputs& in, const MonteCarloOptions& mc) {
  const Engine e(p, in);
  ModelBudget out;
  out.local_gravity_m_s2 = in.local_gravity_m_s2;
  out.local_gravity_u_m_s2 = in.local_gravity_u_m_s2;
  out.gravity_source = in.gravity_source;
  std::vector<ParameterBudget>& budgets = out.parameters;
  for (std::size_t k = 0; k < p.keys.size(); ++k) {
    ParameterBudget pb;
    pb.parameter = p.keys[k].first;
    pb.unit = p.keys[k].second;
    pb.value = p.reported.size() == Eigen::Index(p.keys.size()) ? p.reported(Eigen::Index(k))
                                                                : e.nominal()(Eigen::Index(k));
    budgets.push_back(std::move(pb));
  }
  OutputJacobian jac(p, e);
  const std::size_t n = p.points.size();
  Rows rows(e, budgets);
  for (int c = 0; c < 3; ++c) {
    if (!p.channels[std::size_t(c)] || !(p.type_a_sigma_v[std::size_t(c)] > 0)) continue;
    const double sigma = p.type_a_sigma_v[std::size_t(c)];
    const double dof =
        p.type_a_dof[std::size_t(c)] > 0 ? p.type_a_dof[std::size_t(c)] : infinite_dof;
    rows.per_point(
        p.type_a_source + ", " + channel_names[c], "A", Distribution::normal, sigma,
        p.type_a_per_reading ? "V per reading" : "V", dof,
        p.type_a_holds_angles ? "holds the readings' noise, the resolution and the angle scatter"
                              : "the readings' noise",
        false, n, [&](std::size_t r, Eigen::VectorXd& w) { w = jac.at(r).col(c); },
        [&](std::size_t r) {
          return p.type_a_per_reading
                     ? sigma / std::sqrt(std::max(1.0, p.points[r].readings[std::size_t(c)]))
                     : sigma;
        });
  }
  add_meter_rows(rows, e, p, in, jac);
  std::vector<Eigen::Vector3d> slope(n);
  for (std::size_t r = 0; r < n; ++r) slope[r] = e.angle_slope(r);
  const auto angle_weight = [&](std::size_t r, Eigen::VectorXd& w) {
    const Eigen::Ref<const Eigen::MatrixXd> columns = jac.at(r);
    w.setZero();
    for (int c = 0; c < 3; ++c) w += columns.col(c) * slope[r](c);
  };
  constexpr double rad = 3.14159265358979323846 / 180.0;
  const double u_encoder = 0.5 * in.encoder_resolution_deg * rad / std::sqrt(3.0);
  const double u_tolerance = in.angle_tolerance_deg * rad / std::sqrt(3.0);
  const double u_repeat = in.angle_repeatability_deg * rad;
  const bool angles_in_a = p.type_a_holds_angles;
  rows.per_point(text("stage encoder resolution %g deg (half a count)", in.encoder_resolution_deg),
                 "B", Distribution::rectangular, u_encoder, "rad", infinite_dof, "per position",
                 angles_in_a, n, angle_weight, [&](std::size_t) { return u_encoder; });
  rows.per_point(text("stage in-position tolerance %g deg", in.angle_tolerance_deg), "B",
                 Distribution::rectangular, u_tolerance, "rad", infinite_dof, "per position",
                 angles_in_a, n, angle_weight, [&](std::size_t) { return u_tolerance; });
  rows.per_point(text("stage repeatability %g deg (%s)", in.angle_repeatability_deg, 0,
                      in.stage_source.c_str()),
                 "B", Distribution::normal, u_repeat, "rad", infinite_dof, "per position",
                 angles_in_a, n, angle_weight, [&](std::size_t) { return u_repeat; });
  rows.systematic(text("levelling of the rotation axis, +/- %g deg (%s)", in.levelling_bound_deg, 0,
                       in.levelling_source.c_str()),
                  Distribution::rectangular, in.levelling_bound_deg * rad / std::sqrt(3.0), "rad",
                  "one tilt for the campaign: sin(beta) of gravity along each plane's rotation "
                  "axis through the model's cross-axis terms, cos(beta) in the plane",
                  [&](Draw& d, double v) { d.tilt_rad = v; });
  for (ParameterBudget& pb : budgets) combine_standard(pb);
  std::optional<ModelMonteCarlo> monte_carlo;
  if (mc.trials > 0) monte_carlo = prepare_model_monte_carlo(e, p, in, mc, jac, slope, budgets);
  {
    CoverageDraws draws;  // freed before the Monte Carlo's own draws are made
    for (ParameterBudget& pb : budgets) combine_coverage(pb, draws);
  }
  if (monte_carlo) add_model_monte_carlo(out, e, p, in, mc, *monte_carlo);
  return out;
}

}  // namespace calbench::calibration::detail
