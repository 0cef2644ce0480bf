// The models' descriptions for the budget engine: which outputs each reads, how it computes its
// quantities from them, the sensor's response between positions, and its Type A term.
#include "calbench/calibration/model_budget.hpp"

#include <Eigen/Eigenvalues>
#include <algorithm>
#include <cmath>
#include <limits>
#include <memory>
#include <utility>

#include "budget_model.hpp"
#include "model_budget_engine.hpp"

namespace calbench::calibration {
namespace {

using detail::CampaignPoint;
using detail::ModelProblem;

constexpr const char* xyz = "xyz";

// Per group of positions with one axis under test (one tumble plane), the plane's normal: the
// stage's rotation axis in the sensor frame, oriented by the order of the positions.
std::vector<Eigen::Vector3d> rotation_axes(const std::vector<const Position*>& used) {
  std::vector<Eigen::Vector3d> axes(used.size(), Eigen::Vector3d::UnitZ());
  for (int group = -1; group < 3; ++group) {
    std::vector<std::size_t> members;
    for (std::size_t r = 0; r < used.size(); ++r) {
      const int g = used[r]->axis_under_test ? index_of(*used[r]->axis_under_test) : -1;
      if (g == group && used[r]->specific_force_g) members.push_back(r);
    }
    if (members.size() < 3) continue;
    Eigen::Matrix3d scatter = Eigen::Matrix3d::Zero();
    Eigen::Vector3d turning = Eigen::Vector3d::Zero();
    for (std::size_t m = 0; m < members.size(); ++m) {
      const Vector3& f = *used[members[m]]->specific_force_g;
      const Eigen::Vector3d v(f[0], f[1], f[2]);
      scatter += v * v.transpose();
      const Vector3& g = *used[members[(m + 1) % members.size()]]->specific_force_g;
      turning += v.cross(Eigen::Vector3d(g[0], g[1], g[2]));
    }
    const Eigen::SelfAdjointEigenSolver<Eigen::Matrix3d> eigen(scatter);
    Eigen::Vector3d normal = eigen.eigenvectors().col(0);
    if (normal.dot(turning) < 0) normal = -normal;
    for (std::size_t r : members) axes[r] = normal;
  }
  return axes;
}

ModelProblem points_of(const std::vector<const Position*>& used) {
  ModelProblem p;
  const std::vector<Eigen::Vector3d> axes = rotation_axes(used);
  p.outputs = Eigen::MatrixXd::Zero(Eigen::Index(used.size()), 3);
  p.points.reserve(used.size());
  for (std::size_t r = 0; r < used.size(); ++r) {
    CampaignPoint pt;
    if (used[r]->specific_force_g) {
      const Vector3& f = *used[r]->specific_force_g;
      pt.force = Eigen::Vector3d(f[0], f[1], f[2]);
    }
    pt.axis = axes[r];
    for (int c = 0; c < 3; ++c) {
      pt.readings[std::size_t(c)] =
          double(std::max<std::size_t>(1, used[r]->channel[std::size_t(c)].count));
      if (used[r]->has_output(static_cast<Axis>(c)))
        p.outputs(Eigen::Index(r), c) = used[r]->channel[std::size_t(c)].mean;
    }
    p.points.push_back(pt);
  }
  return p;
}

// The regressors of one channel of a matrix model: 1, f_x, f_y, f_z, then its second-order
// terms.
Eigen::MatrixXd matrix_design(const MatrixFit& fit, const std::vector<const Position*>& used,
                              int c) {
  const auto& q = fit.second_order[std::size_t(c)];
  Eigen::MatrixXd x(Eigen::Index(used.size()), Eigen::Index(4 + q.size()));
  for (std::size_t r = 0; r < used.size(); ++r) {
    const Vector3& f = *used[r]->specific_force_g;
    const auto i = Eigen::Index(r);
    x(i, 0) = 1;
    for (int k = 0; k < 3; ++k) x(i, 1 + k) = f[std::size_t(k)];
    for (std::size_t t = 0; t < q.size(); ++t)
      x(i, Eigen::Index(4 + t)) = f[std::size_t(q[t].first)] * f[std::size_t(q[t].second)];
  }
  return x;
}

// The readings' scatter within positions of channel c, pooled: the standard deviation of one
// reading and its degrees of freedom, sum (n - 1); dof 0 where no position has two readings.
struct WithinPositions {
  double sigma_v = 0;
  double dof = 0;
};

WithinPositions scatter_within_positions(const std::vector<const Position*>& used, int c) {
  double ss = 0, dof = 0;
  for (const Position* q : used) {
    const ChannelStats& s = q->channel[std::size_t(c)];
    if (s.count >= 2 && std::isfinite(s.std_dev)) {
      ss += double(s.count - 1) * s.std_dev * s.std_dev;
      dof += double(s.count - 1);
    }
  }
  return {dof > 0 ? std::sqrt(ss / dof) : 0.0, dof};
}

// One physical effect, one term: the scatter about a model's fit holds, besides the readings'
// noise and the angle scatter, everything the model does not hold: a tilt's sin(beta) along
// each plane's rotation axis (a constant per plane, counted as the levelling row), the meter's
// linearity (its rows) and the model's own lack of fit (the same on error-free data: part of
// the measurand the model defines, which its lack-of-fit check reports). Where positions have
// several readings, the Type A term is therefore the scatter within them (the readings' noise)
// and the angle and resolution rows count as Type B; with one reading per position, the fit's
// residuals are all there is, and the angle rows are in them.
bool use_within_positions(ModelProblem& p, const std::vector<const Position*>& used) {
  std::array<WithinPositions, 3> within{};
  for (int c = 0; c < 3; ++c) {
    if (!p.channels[std::size_t(c)]) continue;
    within[std::size_t(c)] = scatter_within_positions(used, c);
    if (!(within[std::size_t(c)].dof > 0)) return false;
  }
  for (int c = 0; c < 3; ++c) {
    p.type_a_sigma_v[std::size_t(c)] = within[std::size_t(c)].sigma_v;
    p.type_a_dof[std::size_t(c)] = within[std::size_t(c)].dof;
  }
  p.type_a_per_reading = true;
  p.type_a_holds_angles = false;
  p.type_a_source = "scatter within positions (Type A, pooled)";
  return true;
}

}  // namespace

std::optional<CrossAxisSensitivity> cross_axis_from_matrix(const MatrixFit& matrix,
                                                           const TumbleFit& tumble) {
  if (!tumble.pendulous_direction) return std::nullopt;
  const int i = index_of(tumble.axis);
  const Vector3& d = *tumble.pendulous_direction;
  Eigen::Vector3d input = Eigen::Vector3d::Zero();
  input(i) = 1;
  const Eigen::Vector3d o = input.cross(Eigen::Vector3d(d[0], d[1], d[2]));
  const auto& s = matrix.sensitivity_v_per_g[std::size_t(i)];
  const auto& us = matrix.sensitivity_uncertainty_v_per_g[std::size_t(i)];
  double value = 0, var = 0;
  for (int j = 0; j < 3; ++j) {
    value += s[std::size_t(j)] * o(j);
    var += std::pow(us[std::size_t(j)] * o(j), 2);
  }
  const double sii = s[std::size_t(i)];
  CrossAxisSensitivity x;
  x.value = value / sii;
  x.u = std::sqrt(var) / std::fabs(sii);
  x.distribution = Distribution::normal;
  x.source = std::string(matrix.extended ? "the extended" : "the 12-parameter") +
             " matrix model's row u_" + xyz[i] + " along the rotation axis";
  return x;
}

ModelBudget paper_budget(const PaperConstants& paper, const TumbleFit& tumble,
                         std::span<const Position> positions, const TypeBInputs& in,
                         const MonteCarloOptions& mc,
                         const std::optional<CrossAxisSensitivity>& cross_axis) {
  const detail::Refit refit = detail::make_refit(tumble, positions);
  const int a = index_of(tumble.axis);
  ModelProblem p = points_of(refit.design.used);
  for (std::size_t r = 0; r < p.points.size(); ++r) {
    p.points[r].force = refit.frame[r];  // the tumble's frame (a_i, a_p, a_o)
    p.points[r].axis = Eigen::Vector3d::UnitZ();
  }
  p.channels[std::size_t(a)] = true;
  double cross = 0;
  if (refit.design.slots.c_o < 0) {
    if (cross_axis) cross = cross_axis->value;
  }
  const double cross_v_per_g = cross * tumble.scale_factor_v_per_g;
  p.response = [refit, a, cross_v_per_g](const Eigen::Vector3d& v) {
    Eigen::Vector3d y = Eigen::Vector3d::Zero();
    y(a) = refit.model(v) + cross_v_per_g * v(2);
    return y;
  };
  p.estimate = [a](const Eigen::MatrixXd& y) {
    Eigen::VectorXd q(2);
    q(0) = y.col(a).mean();
    q(1) = 0.5 * (y.col(a).maxCoeff() - y.col(a).minCoeff());
    return q;
  };
  // Central differences of the estimate cost a pass over every point per output: above
  // per_position_at_most points (where a sweep's numbers are the ones they always were) the same
  // differences are taken in closed form.
  if (p.points.size() > detail::per_position_at_most)
    p.output_jacobian = [a, &p]() { return detail::paper_constants_output_jacobian(p.outputs, a); };
  p.keys = {{"additive_v", "V"}, {"multiplicative_v_per_g", "V/g"}};
  p.reported = Eigen::Vector2d(paper.additive_v, paper.multiplicative_v_per_g);
  double rss = 0;
  for (double e : tumble.residual_v) rss += e * e;
  const double dof = double(tumble.degrees_of_freedom);
  p.type_a_sigma_v[std::size_t(a)] = dof > 0 ? std::sqrt(rss / dof) : 0.0;
  p.type_a_dof[std::size_t(a)] = dof;
  p.type_a_source = "tumble fit residuals of the same positions (Type A, nu = N - p)";
  p.type_a_holds_angles = true;
  // eq. 6 reads two positions, the peaks, where an angle error moves the output by second order
  // only: the residuals' angle scatter (from every position) does not reach it.
  use_within_positions(p, refit.design.used);
  return detail::model_budget(std::move(p), in, mc);
}

ModelBudget matrix_budget(const MatrixFit& fit, std::span<const Position> positions,
                          const TypeBInputs& in, const MonteCarloOptions& mc) {
  std::vector<const Position*> used;
  for (std::size_t i : fit.position_index) used.push_back(&positions[i]);
  ModelProblem p = points_of(used);
  p.channels = {true, true, true};
  // Held once for the estimate and the Jacobian, by them alone (model_budget frees them before
  // the trials where those do not refit): terms x n per channel.
  auto projections = std::make_shared<std::array<Eigen::MatrixXd, 3>>();
  std::array<Eigen::MatrixXd, 3>& projection = *projections;
  for (int c = 0; c < 3; ++c) {
    const Eigen::MatrixXd x = matrix_design(fit, used, c);
    projection[std::size_t(c)] = (x.transpose() * x).ldlt().solve(x.transpose());
    const double n = double(used.size()), terms = double(x.cols());
    p.type_a_sigma_v[std::size_t(c)] =
        fit.residual_rms_v[std::size_t(c)] * std::sqrt(n / (n - terms));
    p.type_a_dof[std::size_t(c)] = n - terms;
  }
  p.type_a_source = std::string("fit residuals of the ") +
                    (fit.extended ? "extended" : "12-parameter") +
                    " matrix model (Type A, nu = N - p)";
  p.type_a_holds_angles = true;
  use_within_positions(p, used);
  p.response = [fit](const Eigen::Vector3d& f) {
    Eigen::Vector3d y;
    for (int c = 0; c < 3; ++c) {
      y(c) = fit.offset_v[std::size_t(c)];
      for (int k = 0; k < 3; ++k)
        y(c) += fit.sensitivity_v_per_g[std::size_t(c)][std::size_t(k)] * f(k);
      for (const SecondOrderTerm& t : fit.second_order[std::size_t(c)])
        y(c) += t.coefficient_v * f(t.first) * f(t.second);
    }
    return y;
  };
  for (int c = 0; c < 3; ++c) p.keys.push_back({std::string("offset_") + xyz[c] + "_v", "V"});
  for (int c = 0; c < 3; ++c)
    for (int k = 0; k < 3; ++k)
      p.keys.push_back({std::string("sensitivity_") + xyz[c] + xyz[k] + "_v_per_g", "V/g"});
  std::array<int, 3> k2_slot{-1, -1, -1};
  for (int c = 0; c < 3; ++c)
    for (std::size_t t = 0; t < fit.second_order[std::size_t(c)].size(); ++t) {
      const SecondOrderTerm& term = fit.second_order[std::size_t(c)][t];
      if (term.first == c && term.second == c) {
        k2_slot[std::size_t(c)] = int(4 + t);
        p.keys.push_back({std::string("k2_") + xyz[c] + "_g_per_g2", "g/g^2"});
      }
    }
  {
    std::vector<double> reported;
    for (int c = 0; c < 3; ++c) reported.push_back(fit.offset_v[std::size_t(c)]);
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 3; ++k)
        reported.push_back(fit.sensitivity_v_per_g[std::size_t(c)][std::size_t(k)]);
    for (int c = 0; c < 3; ++c)
      if (k2_slot[std::size_t(c)] >= 0)
        reported.push_back(fit.k2_g_per_g2[std::size_t(c)].value_or(0));
    p.reported = Eigen::Map<const Eigen::VectorXd>(reported.data(), Eigen::Index(reported.size()));
  }
  // Linear in the outputs but for K2 = q_cc / S_cc: its row by the quotient rule, at the fit's
  // coefficients (the outputs are the fit's from here on).
  std::array<Eigen::VectorXd, 3> at_fit;
  for (int c = 0; c < 3; ++c)
    at_fit[std::size_t(c)] = projection[std::size_t(c)] * p.outputs.col(c);
  const Eigen::Index quantities = Eigen::Index(p.keys.size());
  p.output_jacobian_at = [projections, at_fit, k2_slot, quantities](std::size_t point,
                                                                    Eigen::MatrixXd& columns) {
    const auto r = Eigen::Index(point);
    columns.setZero(quantities, 3);
    int next = 12;
    for (int c = 0; c < 3; ++c) {
      const Eigen::MatrixXd& pc = (*projections)[std::size_t(c)];
      columns(c, c) = pc(0, r);
      for (int k = 0; k < 3; ++k) columns(3 + 3 * c + k, c) = pc(1 + k, r);
      const int slot = k2_slot[std::size_t(c)];
      if (slot < 0) continue;
      const double s = at_fit[std::size_t(c)](1 + c), q = at_fit[std::size_t(c)](slot);
      columns(next, c) = pc(slot, r) / s - q * pc(1 + c, r) / (s * s);
      ++next;
    }
  };
  p.estimate = [projections = std::move(projections), k2_slot](const Eigen::MatrixXd& y) {
    const std::array<Eigen::MatrixXd, 3>& projection = *projections;
    std::array<Eigen::VectorXd, 3> coefficients;
    for (int c = 0; c < 3; ++c)
      coefficients[std::size_t(c)] = projection[std::size_t(c)] * y.col(c);
    int count = 12;
    for (int s : k2_slot) count += s >= 0 ? 1 : 0;
    Eigen::VectorXd q(count);
    for (int c = 0; c < 3; ++c) q(c) = coefficients[std::size_t(c)](0);
    for (int c = 0; c < 3; ++c)
      for (int k = 0; k < 3; ++k) q(3 + 3 * c + k) = coefficients[std::size_t(c)](1 + k);
    int next = 12;
    for (int c = 0; c < 3; ++c)
      if (k2_slot[std::size_t(c)] >= 0)
        q(next++) = coefficients[std::size_t(c)](k2_slot[std::size_t(c)]) /
                    coefficients[std::size_t(c)](1 + c);
    return q;
  };
  return detail::model_budget(std::move(p), in, mc);
}

namespace {

// The norm model's parameters x = (a_yz, a_zy, a_zx, s_x, s_y, s_z, b_x, b_y, b_z) refitted on
// outputs u by the chord method from x0, the fit's: Gauss-Newton steps with the Jacobian of the
// fit's solution, factorised once (a trial's outputs differ from the fitted ones by their
// errors only, which move the Jacobian by as little: the steps contract by that ratio).
class NormRefit {
 public:
  NormRefit(const Eigen::VectorXd& x0, const Eigen::MatrixXd& u0) : x0_(x0) {
    Eigen::VectorXd r(u0.rows()), rh(u0.rows());
    Eigen::MatrixXd j(u0.rows(), 9);
    residuals(x0, u0, r);
    for (int c = 0; c < 9; ++c) {
      Eigen::VectorXd xh = x0;
      const double h = 1e-7 * std::max(1.0, std::fabs(x0(c)));
      xh(c) += h;
      residuals(xh, u0, rh);
      j.col(c) = (rh - r) / h;
    }
    step_ = (j.transpose() * j).ldlt().solve(j.transpose());
  }

  // d x / d u_i at the fit (implicit function theorem, x0 a least-squares solution) into
  // `columns`: 9 x 3, column c for u_i's channel c.
  void jacobian_at(const Eigen::MatrixXd& u, Eigen::Index i, Eigen::MatrixXd& columns) const {
    const Eigen::VectorXd& x = x0_;
    Eigen::Matrix3d t;
    t << 1, -x(0), x(1), 0, 1, -x(2), 0, 0, 1;
    columns.resize(9, 3);
    const Eigen::Vector3d k((u(i, 0) - x(6)) / x(3), (u(i, 1) - x(7)) / x(4),
                            (u(i, 2) - x(8)) / x(5));
    const Eigen::Vector3d f = t * k;
    const Eigen::RowVector3d df_dk = f.transpose() * t / f.norm();
    for (int c = 0; c < 3; ++c) columns.col(c) = step_.col(i) * (df_dk(c) / x(3 + c));
  }

  Eigen::VectorXd operator()(const Eigen::MatrixXd& u) const {
    Eigen::VectorXd x = x0_, r(u.rows());
    for (int iteration = 0; iteration < 30; ++iteration) {
      residuals(x, u, r);
      const Eigen::VectorXd step = step_ * r;
      x -= step;
      if (step.norm() < 1e-13 * std::max(1.0, x.norm())) break;
    }
    return x;
  }

 private:
  static void residuals(const Eigen::VectorXd& x, const Eigen::MatrixXd& u, Eigen::VectorXd& r) {
    for (Eigen::Index i = 0; i < u.rows(); ++i) {
      const double kx = (u(i, 0) - x(6)) / x(3), ky = (u(i, 1) - x(7)) / x(4),
                   kz = (u(i, 2) - x(8)) / x(5);
      const Eigen::Vector3d f(kx - x(0) * ky + x(1) * kz, ky - x(2) * kz, kz);
      r(i) = 1 - f.norm();
    }
  }

  Eigen::VectorXd x0_;
  Eigen::MatrixXd step_;  // (J^T J)^-1 J^T at x0
};

}  // namespace

ModelBudget norm_budget(const NormFit& fit, const MatrixFit& response,
                        std::span<const Position> positions, const TypeBInputs& in,
                        const MonteCarloOptions& mc) {
  std::vector<const Position*> used;
  for (const Position& p : positions)
    if (p.has_all_outputs()) used.push_back(&p);
  ModelProblem p = points_of(used);
  p.channels = {true, true, true};
  Eigen::VectorXd x0(9);
  x0 << fit.misalignment_rad.yz, fit.misalignment_rad.zy, fit.misalignment_rad.zx,
      fit.scale_per_g[0], fit.scale_per_g[1], fit.scale_per_g[2], fit.bias[0], fit.bias[1],
      fit.bias[2];
  // Held once for the estimate and the Jacobian, by them alone: its step is 9 x n.
  auto refit = std::make_shared<const NormRefit>(x0, p.outputs);
  p.output_jacobian_at = [refit, &p](std::size_t point, Eigen::MatrixXd& columns) {
    refit->jacobian_at(p.outputs, Eigen::Index(point), columns);
    // The budget's order of the quantities: biases, scales, misalignments.
    const Eigen::Matrix<double, 9, 3> x_order = columns;
    const int order[] = {6, 7, 8, 3, 4, 5, 0, 1, 2};
    for (int k = 0; k < 9; ++k) columns.row(k) = x_order.row(order[k]);
  };
  p.estimate = [refit = std::move(refit)](const Eigen::MatrixXd& u) {
    const Eigen::VectorXd x = (*refit)(u);
    Eigen::VectorXd q(9);
    q << x(6), x(7), x(8), x(3), x(4), x(5), x(0), x(1), x(2);
    return q;
  };
  p.reported.resize(9);
  p.reported << x0(6), x0(7), x0(8), x0(3), x0(4), x0(5), x0(0), x0(1), x0(2);
  for (int c = 0; c < 3; ++c) p.keys.push_back({std::string("bias_") + xyz[c], "V"});
  for (int c = 0; c < 3; ++c) p.keys.push_back({std::string("scale_") + xyz[c] + "_per_g", "V/g"});
  p.keys.push_back({"misalignment_yz_rad", "rad"});
  p.keys.push_back({"misalignment_zy_rad", "rad"});
  p.keys.push_back({"misalignment_zx_rad", "rad"});
  p.response = [response](const Eigen::Vector3d& f) {
    Eigen::Vector3d y;
    for (int c = 0; c < 3; ++c) {
      y(c) = response.offset_v[std::size_t(c)];
      for (int k = 0; k < 3; ++k)
        y(c) += response.sensitivity_v_per_g[std::size_t(c)][std::size_t(k)] * f(k);
      for (const SecondOrderTerm& t : response.second_order[std::size_t(c)])
        y(c) += t.coefficient_v * f(t.first) * f(t.second);
    }
    return y;
  };
  // Type A: the readings' scatter within positions, which is all the noise the norm model sees
  // (it reads no angle); with one reading per position, the matrix model's residuals.
  const bool pooled = use_within_positions(p, used);
  if (!pooled) {
    const double n = double(response.positions);
    for (int c = 0; c < 3; ++c) {
      // The residuals are the matrix fit's: its own terms (the 12-parameter fit's four, the
      // response's K2 from the tumbles aside).
      const double terms =
          double(4 + (response.extended ? response.second_order[std::size_t(c)].size() : 0));
      p.type_a_sigma_v[std::size_t(c)] =
          response.residual_rms_v[std::size_t(c)] * std::sqrt(n / (n - terms));
      p.type_a_dof[std::size_t(c)] = n - terms;
    }
    p.type_a_source = "fit residuals of the matrix model (Type A, nu = N - p)";
  }
  return detail::model_budget(std::move(p), in, mc);
}

Eigen::MatrixXd detail::paper_constants_output_jacobian(const Eigen::MatrixXd& outputs,
                                                        int channel) {
  const Eigen::VectorXd y = outputs.col(channel);
  const Eigen::Index n = y.size();
  Eigen::Index highest = 0, lowest = 0;
  y.maxCoeff(&highest);
  y.minCoeff(&lowest);
  double second_highest = -std::numeric_limits<double>::infinity();
  double second_lowest = std::numeric_limits<double>::infinity();
  for (Eigen::Index r = 0; r < n; ++r) {
    if (r != highest) second_highest = std::max(second_highest, y(r));
    if (r != lowest) second_lowest = std::min(second_lowest, y(r));
  }
  Eigen::MatrixXd j = Eigen::MatrixXd::Zero(2, 3 * n);
  for (Eigen::Index r = 0; r < n; ++r) {
    const double h = 1e-6 * std::max(1.0, std::fabs(y(r)));
    const double others_max = r == highest ? second_highest : y(highest);
    const double others_min = r == lowest ? second_lowest : y(lowest);
    const double max_change = std::max(y(r) + h, others_max) - std::max(y(r) - h, others_max);
    const double min_change = std::min(y(r) + h, others_min) - std::min(y(r) - h, others_min);
    j(0, 3 * r + channel) = 1.0 / double(n);
    j(1, 3 * r + channel) = 0.5 * (max_change - min_change) / (2 * h);
  }
  return j;
}

}  // namespace calbench::calibration
