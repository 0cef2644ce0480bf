// The Monte Carlo of the tumble budget (JCGM 101), beside the propagation in uncertainty.cpp.
#include <Eigen/Eigenvalues>
#include <algorithm>
#include <array>
#include <cmath>
#include <numbers>
#include <optional>
#include <utility>
#include <vector>

#include "budget_model.hpp"

namespace calbench::calibration::detail {
namespace {

// The inputs of a trial that act on the whole sweep at once.
struct SystematicDraw {
  double gain = 0;
  double offset_v = 0;
  double tilt_rad = 0;
  double sigma_v = 0;  // the Type A noise's standard deviation, drawn from its posterior
  double linearity_even_v = 0, linearity_odd_v = 0;
  double cross_axis_v_per_g = 0;  // the channel's response to the rotation axis, this trial
};

// A centred normal vector of covariance C, drawn as C^(1/2) z: the principal square root
// (V sqrt(L) V^T of C's eigen-decomposition) draws a semidefinite C (a coefficient the
// per-position inputs do not move) as well, and is unique and continuous in C, so that inputs
// that differ in their last digits (a replay's readings) give the same draws to as many digits;
// V sqrt(L) alone would not be (an eigenvector's sign, or a basis of equal eigenvalues, may turn).
class NormalVector {
 public:
  NormalVector() = default;
  explicit NormalVector(const Eigen::MatrixXd& covariance) {
    const Eigen::SelfAdjointEigenSolver<Eigen::MatrixXd> eigen(covariance);
    const Eigen::VectorXd root = eigen.eigenvalues().cwiseMax(0.0).cwiseSqrt();
    factor_ = eigen.eigenvectors() * root.asDiagonal() * eigen.eigenvectors().transpose();
  }
  void add_to(Eigen::VectorXd& out, Random& random, double scale = 1.0) const {
    for (Eigen::Index j = 0; j < factor_.cols(); ++j)
      out += (scale * random.normal()) * factor_.col(j);
  }

 private:
  Eigen::MatrixXd factor_;
};

// The per-position inputs summed through the fixed estimator (the fit's projection P): a
// trial's coefficients are
//   (1 + gain) (F(tilt) + P (theta o d + theta^2 o d2 / 2)) + offset P 1 + P e,
// F(tilt) the projected model under the tilt alone (interpolated on Chebyshev nodes, exact to
// rounding for the tilts of a levelled stage), d and d2 the model's first and second derivative
// in each position's angle. The angle noise theta and the output noise e are independent between
// positions: their sums through P are normal vectors with the exact covariance (exact in
// distribution for the normal inputs; the rectangular ones are summed as normal, the shape they
// lose is bounded by shape_error), and the second-order angle term enters with its mean.
class EstimatorSums {
 public:
  EstimatorSums(const Refit& refit, const TypeBInputs& in, const TypeBBounds& b, bool fit_noise)
      : refit_(refit) {
    const std::size_t n = refit.frame.size();
    const Eigen::MatrixXd& p = refit.projection;
    tilt_bound_ = b.tilt_bound_rad;
    for (std::size_t j = 0; j < nodes; ++j) {
      const double x = std::cos(std::numbers::pi * (2.0 * double(j) + 1) / (2.0 * nodes));
      Perturbation tilted;
      tilted.tilt_rad = x * tilt_bound_;
      node_x_[j] = x;
      node_f_[j] = p * refit.outputs(tilted);
    }
    ones_ = p * Eigen::VectorXd::Ones(Eigen::Index(n));
    // Inside the fit's residuals when those are the Type A term: not drawn again.
    const double outside = fit_noise ? 0.0 : 1.0;
    const double half_encoder = outside * 0.5 * in.encoder_resolution_deg * rad_per_deg;
    const double tolerance = outside * in.angle_tolerance_deg * rad_per_deg;
    const double rectangular_angle_var =
        half_encoder * half_encoder / 3 + tolerance * tolerance / 3;
    angle_var_ = rectangular_angle_var + outside * b.u_repeat * b.u_repeat;
    angle_kurtosis_ = -2.0 / 15 * (std::pow(half_encoder, 4) + std::pow(tolerance, 4));
    d_.resize(Eigen::Index(n));
    d2_.resize(Eigen::Index(n));
    Eigen::VectorXd even_shape = Eigen::VectorXd::Zero(Eigen::Index(n));
    Eigen::VectorXd odd_shape = Eigen::VectorXd::Zero(Eigen::Index(n));
    Eigen::VectorXd type_a_weight = Eigen::VectorXd::Zero(Eigen::Index(n));
    Eigen::VectorXd output_var = Eigen::VectorXd::Zero(Eigen::Index(n));
    output_kurtosis_.resize(Eigen::Index(n));
    for (std::size_t r = 0; r < n; ++r) {
      const Eigen::Vector3d& v = refit.frame[r];
      const auto turned = [&](double a) {
        return refit.model(Eigen::Vector3d(std::cos(a) * v(0) - std::sin(a) * v(1),
                                           std::sin(a) * v(0) + std::cos(a) * v(1), v(2)));
      };
      const double h = 1e-6, h2 = 1e-3;
      const auto i = Eigen::Index(r);
      d_(i) = (turned(h) - turned(-h)) / (2 * h);
      d2_(i) = (turned(h2) - 2 * turned(0) + turned(-h2)) / (h2 * h2);
      const double readings = std::max(1.0, refit.readings[r]);
      type_a_weight(i) = fit_noise ? 1.0 : 1.0 / readings;
      // The noise adder is the readings' noise, inside either Type A term.
      const double half_resolution = outside * 0.5 * b.resolution_v;
      output_var(i) = half_resolution * half_resolution / 3;
      output_kurtosis_(i) = -2.0 / 15 * std::pow(half_resolution, 4);
      const double y = refit.model(v);
      Perturbation unit_even, unit_odd;
      unit_even.linearity_even_v = 1;
      unit_odd.linearity_odd_v = 1;
      even_shape(i) = refit.linearity(y, unit_even);
      odd_shape(i) = refit.linearity(y, unit_odd);
    }
    even_ = p * even_shape;
    odd_ = p * odd_shape;
    angle_mean_ = 0.5 * angle_var_ * (p * d2_);
    angle_ = NormalVector(angle_var_ * weighted_gram(d_.array().square().matrix()));
    type_a_ = NormalVector(weighted_gram(type_a_weight));
    output_ = NormalVector(weighted_gram(output_var));
  }

  Eigen::VectorXd coefficients(const SystematicDraw& s, Random& random) const {
    Eigen::VectorXd model = tilted(s.tilt_rad) + angle_mean_;
    angle_.add_to(model, random);
    // The cross-axis response of this trial against the one F(tilt) was made with.
    model += (s.cross_axis_v_per_g - refit_.cross_axis_v_per_g) * std::sin(s.tilt_rad) * ones_;
    Eigen::VectorXd c = (1 + s.gain) * model + s.offset_v * ones_ + s.linearity_even_v * even_ +
                        s.linearity_odd_v * odd_;
    type_a_.add_to(c, random, s.sigma_v);
    output_.add_to(c, random);
    return c;
  }

  // For the parameters' sensitivities to the coefficients J (parameter_count x coefficients),
  // a bound on how far what the sums leave out moves the 95 % ends of parameter k, whose
  // standard uncertainty is u: the rectangular sums' fourth cumulant through the
  // Cornish-Fisher term (z^3 - 3 z) / 24 at z = 1.96, and the scatter of the second-order
  // angle term about its mean (Var theta^2 <= 2 Var(theta)^2).
  double shape_error(const Eigen::MatrixXd& jacobian, int k, double u) const {
    if (!(u > 0)) return 0;
    const Eigen::VectorXd g = (jacobian.row(k) * refit_.projection).transpose();
    double kurtosis = 0, quadratic_var = 0;
    for (Eigen::Index r = 0; r < g.size(); ++r) {
      const double angle_weight = g(r) * d_(r);
      kurtosis +=
          std::pow(angle_weight, 4) * angle_kurtosis_ + std::pow(g(r), 4) * output_kurtosis_(r);
      quadratic_var += std::pow(0.5 * g(r) * d2_(r), 2) * 2 * angle_var_ * angle_var_;
    }
    constexpr double z = 1.959964;
    const double cornish_fisher = (z * z * z - 3 * z) / 24;
    return cornish_fisher * std::fabs(kurtosis) / (u * u * u) + std::sqrt(quadratic_var);
  }

 private:
  static constexpr std::size_t nodes = 5;

  // P diag(w) P^T.
  Eigen::MatrixXd weighted_gram(const Eigen::VectorXd& w) const {
    const Eigen::MatrixXd scaled = refit_.projection * w.cwiseMax(0.0).cwiseSqrt().asDiagonal();
    return scaled * scaled.transpose();
  }

  // F(tilt): Lagrange interpolation on the Chebyshev nodes of [-bound, bound].
  Eigen::VectorXd tilted(double tilt_rad) const {
    if (!(tilt_bound_ > 0)) return node_f_[0];
    const double x = tilt_rad / tilt_bound_;
    Eigen::VectorXd f = Eigen::VectorXd::Zero(node_f_[0].size());
    for (std::size_t j = 0; j < nodes; ++j) {
      double w = 1;
      for (std::size_t m = 0; m < nodes; ++m)
        if (m != j) w *= (x - node_x_[m]) / (node_x_[j] - node_x_[m]);
      f += w * node_f_[j];
    }
    return f;
  }

  const Refit& refit_;
  double tilt_bound_ = 0;
  std::array<double, nodes> node_x_{};
  std::array<Eigen::VectorXd, nodes> node_f_;
  Eigen::VectorXd ones_, even_, odd_;
  double angle_var_ = 0, angle_kurtosis_ = 0;
  Eigen::VectorXd d_, d2_, output_kurtosis_;
  Eigen::VectorXd angle_mean_;
  NormalVector angle_, type_a_, output_;
};

// Monte Carlo (JCGM 101): every input drawn from its distribution, systematic ones once per
// trial for the whole sweep, and the sweep refitted on its design. Holds the draws of each
// budgeted parameter (and last, the scale factor in SI units) and the u of each block.
class MonteCarloDraws {
 public:
  MonteCarloDraws(const Refit& refit, const TypeAScatter& a, const TypeBInputs& in,
                  const TypeBBounds& b, const TumbleBudget& budget, const MonteCarloOptions& mc)
      : refit_(refit),
        a_(a),
        in_(in),
        b_(b),
        fit_noise_(budget.parameters.front().contributions.front().counted),
        k1_(refit.parameters(refit.outputs({}))(0)),
        random_(mc.seed),
        samples_(budget.parameters.size() + 1),
        block_u_(budget.parameters.size() + 1) {
    for (const ParameterBudget& pb : budget.parameters)
      for (const Budgeted& budgeted_parameter : budgeted)
        if (pb.parameter == budgeted_parameter.key) slot_.push_back(budgeted_parameter.index);
    if (mc.method == MonteCarloMethod::per_position) return;
    // A small sweep costs little per trial: drawn exactly, position by position.
    if (mc.method == MonteCarloMethod::automatic && refit.frame.size() <= per_position_at_most)
      return;
    sums_.emplace(refit, in, b, fit_noise_);
    if (mc.method == MonteCarloMethod::through_estimator) return;
    for (std::size_t i = 0; i < slot_.size(); ++i) {
      const double u = budget.parameters[i].combined_standard_uncertainty;
      if (sums_->shape_error(refit.jacobian, slot_[i], u) > 0.1 * numerical_tolerance(u)) {
        sums_.reset();
        return;
      }
    }
  }

  bool through_estimator() const { return sums_.has_value(); }

  void reserve(std::size_t trials) {
    for (std::vector<double>& s : samples_) s.reserve(trials);
  }
  std::size_t trials() const { return samples_[0].size(); }

  // `trials` more draws, as one block.
  void run_block(std::size_t trials) {
    const std::size_t n = refit_.frame.size();
    const std::size_t count = samples_.size();
    const std::size_t begin = samples_[0].size();
    Perturbation p;
    if (!sums_) {
      p.angle_rad.assign(n, 0.0);
      p.extra_v.assign(n, 0.0);
    }
    for (std::size_t t = 0; t < trials; ++t) {
      Eigen::VectorXd q;
      if (sums_) {
        q = parameters_of(sums_->coefficients(draw_systematic(), random_), refit_.design.slots);
      } else {
        draw_sweep_inputs(p);
        q = refit_.parameters(refit_.outputs(p));
      }
      if (in_.temperature_c) {
        const double dt = b_.delta_t + in_.temperature_u_c * random_.normal();
        const double alpha = random_.symmetric(in_.scale_tempco_per_k);
        const double beta = random_.symmetric(in_.bias_tempco_g_per_k);
        q(1) += beta * dt;
        q(2) += q(0) * beta * dt;
        q(0) *= 1 + alpha * dt;
      }
      for (std::size_t i = 0; i + 1 < count; ++i) samples_[i].push_back(q(slot_[i]));
      const double g = in_.local_gravity_m_s2 + in_.local_gravity_u_m_s2 * random_.normal();
      samples_[count - 1].push_back(q(0) / g);
    }
    for (std::size_t i = 0; i < count; ++i) {
      double m = 0, s = 0;
      const std::size_t h = samples_[i].size() - begin;
      for (std::size_t t = begin; t < samples_[i].size(); ++t) m += samples_[i][t] / double(h);
      for (std::size_t t = begin; t < samples_[i].size(); ++t)
        s += (samples_[i][t] - m) * (samples_[i][t] - m);
      block_u_[i].push_back(std::sqrt(s / double(h - 1)));
    }
  }

  // JCGM 101 7.9.4: twice the standard deviation of the block estimates of u, over
  // sqrt(blocks), is within the numerical tolerance of every u.
  bool stable() const {
    for (const std::vector<double>& bu : block_u_) {
      if (bu.size() < 2) return false;
      double m = 0, s = 0;
      for (double v : bu) m += v / double(bu.size());
      for (double v : bu) s += (v - m) * (v - m);
      const double sd = std::sqrt(s / double(bu.size() - 1));
      if (!(2 * sd / std::sqrt(double(bu.size())) <= numerical_tolerance(m))) return false;
    }
    return true;
  }

  // The draws of parameter i, taken (they are left empty).
  std::vector<double> take(std::size_t i) { return std::move(samples_[i]); }

 private:
  // The inputs of a trial that act on the whole sweep: the meter's gain and offset, the tilt
  // of the rotation axis, the Type A noise's standard deviation from its chi-square posterior.
  SystematicDraw draw_systematic() {
    SystematicDraw s;
    if (b_.meter.from_certificate) {
      s.gain = b_.u_gain * random_.normal();
      s.offset_v = b_.u_offset * random_.normal();
    } else {
      s.gain = random_.symmetric(b_.accuracy.reading_fraction);
      s.offset_v = random_.symmetric(b_.accuracy.range_fraction * in_.meter_range_v);
    }
    s.tilt_rad = random_.symmetric(b_.tilt_bound_rad);
    s.offset_v += random_.symmetric(b_.autozero_off_v);
    s.linearity_even_v = random_.symmetric(0.5 * b_.linearity_v);
    s.linearity_odd_v = random_.symmetric(0.5 * b_.linearity_v);
    const CrossAxisSensitivity& x = b_.cross_axis;
    const double cross = x.distribution == Distribution::rectangular
                             ? x.value + random_.symmetric(std::sqrt(3.0) * x.u)
                             : x.value + x.u * random_.normal();
    s.cross_axis_v_per_g = k1_ * cross;
    s.sigma_v =
        fit_noise_
            ? (a_.dof_fit > 0 ? a_.s_fit * std::sqrt(a_.dof_fit / random_.chi_square(a_.dof_fit))
                              : 0.0)
            : a_.s_pooled * std::sqrt(a_.pooled_dof / random_.chi_square(a_.pooled_dof));
    return s;
  }

  // The meter's and the stage's errors of one trial, and the Type A noise of each position.
  void draw_sweep_inputs(Perturbation& p) {
    const SystematicDraw s = draw_systematic();
    p.gain = s.gain;
    p.offset_v = s.offset_v;
    p.tilt_rad = s.tilt_rad;
    p.linearity_even_v = s.linearity_even_v;
    p.linearity_odd_v = s.linearity_odd_v;
    p.cross_axis_v_per_g = s.cross_axis_v_per_g;
    // One effect, one draw: the fit's residuals (when they are the Type A term) hold the angle
    // scatter and the resolution, and either Type A term the readings' noise (the adder).
    for (std::size_t r = 0; r < refit_.frame.size(); ++r) {
      if (fit_noise_) {
        p.extra_v[r] = s.sigma_v * random_.normal();
        continue;
      }
      p.angle_rad[r] = random_.symmetric(0.5 * in_.encoder_resolution_deg * rad_per_deg) +
                       random_.symmetric(in_.angle_tolerance_deg * rad_per_deg) +
                       b_.u_repeat * random_.normal();
      p.extra_v[r] = s.sigma_v / std::sqrt(std::max(1.0, refit_.readings[r])) * random_.normal() +
                     random_.symmetric(0.5 * b_.resolution_v);
    }
  }

  const Refit& refit_;
  const TypeAScatter& a_;
  const TypeBInputs& in_;
  const TypeBBounds& b_;
  bool fit_noise_;
  double k1_;
  Random random_;
  std::vector<std::vector<double>> samples_;
  std::vector<std::vector<double>> block_u_;
  std::vector<int> slot_;              // index into the parameter vector of each budgeted parameter
  std::optional<EstimatorSums> sums_;  // set: the trials go through the fixed estimator
};

}  // namespace

namespace {

// Puts v[r] for every rank r in `ranks` where a sort of v would put it (the other elements in
// some order): the ranks in close runs are placed by selection and a sort of the run alone,
// which leaves the values a full sort gives at those ranks without the sort's cost.
void place_order_statistics(std::vector<double>& v, std::vector<std::size_t> ranks) {
  std::sort(ranks.begin(), ranks.end());
  ranks.erase(std::unique(ranks.begin(), ranks.end()), ranks.end());
  const std::size_t close = v.size() / 16 + 2;
  auto placed = v.begin();  // [begin, placed) holds the smallest values (in no order)
  for (std::size_t i = 0; i < ranks.size();) {
    std::size_t j = i;
    while (j + 1 < ranks.size() && ranks[j + 1] - ranks[j] <= close) ++j;
    const auto first = v.begin() + std::ptrdiff_t(ranks[i]);
    const auto last = v.begin() + std::ptrdiff_t(ranks[j]);
    std::nth_element(placed, first, v.end());
    if (last > first) {
      std::nth_element(first + 1, last, v.end());
      std::sort(first + 1, last);
    }
    placed = last + 1;
    i = j + 1;
  }
}

}  // namespace

// The summary of one parameter's draws `v` (its order statistics placed here), against its
// propagated budget.
MonteCarloSummary summarise(std::vector<double> v, const ParameterBudget& pb) {
  // A trial refits the measured data with the inputs' errors drawn once more: it moves the
  // estimate by the errors' effect, and the measurand is the estimate less that effect. The
  // distribution of the measurand is the trials' reflected about the value: the same for a
  // symmetric effect, and the right side for one that is not (the tilt's cos(beta) only shrinks).
  for (double& x : v) x = 2 * pb.value - x;
  MonteCarloSummary s;
  s.trials = v.size();
  for (double x : v) s.mean += x / double(v.size());
  double ss = 0;
  for (double x : v) ss += (x - s.mean) * (x - s.mean);
  s.standard_uncertainty = std::sqrt(ss / double(v.size() - 1));
  const auto quantile_ranks = [&](double q) {
    const double pos = q * double(v.size() - 1);
    const std::size_t lo = std::size_t(std::floor(pos));
    return std::pair(lo, std::min(v.size() - 1, lo + 1));
  };
  const auto quantile = [&](double q) {
    const auto [lo, hi] = quantile_ranks(q);
    return v[lo] + (q * double(v.size() - 1) - double(lo)) * (v[hi] - v[lo]);
  };
  // The interval's ends and the order statistics on either side of each (end_error below)
  // are all the draws are read at.
  const double m = double(v.size());
  const double k = std::max(10.0, std::sqrt(m));
  std::vector<std::size_t> ranks;
  for (const double q : {0.025, 0.975})
    for (const double at : {q, std::min(1.0, q + k / m), std::max(0.0, q - k / m)}) {
      const auto [lo, hi] = quantile_ranks(at);
      ranks.insert(ranks.end(), {lo, hi});
    }
  place_order_statistics(v, std::move(ranks));
  s.low_95 = quantile(0.025);
  s.high_95 = quantile(0.975);
  s.tolerance = numerical_tolerance(pb.combined_standard_uncertainty);
  // JCGM 101 8.2 compares within the numerical tolerance of u; a fixed number of trials also
  // leaves the interval ends a sampling error of their own (sqrt(p (1 - p) / M) / pdf, the
  // pdf from the spacing of the order statistics), and the linearised k a like one from its
  // own draws: three of those errors are allowed besides, so that agreement is not decided by
  // the luck of the draw.
  const auto end_error = [&](double q) {
    const double spacing = quantile(std::min(1.0, q + k / m)) - quantile(std::max(0.0, q - k / m));
    const double pdf = spacing > 0 ? (2 * k / m) / spacing : 0;
    return pdf > 0 ? std::sqrt(q * (1 - q) / m) / pdf : 0.0;
  };
  const double allowed_low = s.tolerance + 3 * end_error(0.025);
  const double allowed_high = s.tolerance + 3 * end_error(0.975);
  s.agrees_with_lpu = std::fabs(pb.value - pb.expanded_uncertainty - s.low_95) <= allowed_low &&
                      std::fabs(pb.value + pb.expanded_uncertainty - s.high_95) <= allowed_high;
  return s;
}

void add_monte_carlo(TumbleBudget& out, const Refit& refit, const TypeAScatter& a,
                     const TypeBInputs& in, const TypeBBounds& b, const MonteCarloOptions& mc) {
  MonteCarloDraws draws(refit, a, in, b, out, mc);
  const std::size_t first_block = std::max<std::size_t>(mc.trials, 100);
  // The first block's draws at their size; adaptive blocks after it grow them as push_back does.
  draws.reserve(first_block);
  draws.run_block(first_block);
  if (mc.adaptive) {
    while (draws.trials() + mc.trials <= mc.max_trials && !draws.stable())
      draws.run_block(mc.trials);
  }
  const std::size_t count = out.parameters.size() + 1;
  for (std::size_t i = 0; i < count; ++i) {
    ParameterBudget& pb = i + 1 < count ? out.parameters[i] : out.scale_factor_v_per_m_s2;
    // Taken, not copied: each parameter's draws are sorted for its quantiles and then freed.
    pb.monte_carlo = summarise(draws.take(i), pb);
    if (!pb.monte_carlo->agrees_with_lpu) out.monte_carlo_disagrees = true;
  }
}

}  // namespace calbench::calibration::detail
