#include "budget_model.hpp"

#include <algorithm>

namespace calbench::calibration::detail {

Refit make_refit(const TumbleFit& fit, std::span<const Position> positions) {
  Refit r{detail::tumble_design(positions, fit.axis, fit.harmonics_requested), {}, {}, {}, {}, {}};
  const Eigen::MatrixXd& x = r.design.x;
  r.projection = (x.transpose() * x).ldlt().solve(x.transpose());
  const auto n = x.rows();
  // The refits need the projection, not the design it came from.
  r.design.x.resize(0, 0);
  Eigen::VectorXd y(n);
  for (Eigen::Index i = 0; i < n; ++i)
    y(i) = r.design.used[std::size_t(i)]->channel[index_of(fit.axis)].mean;
  r.coefficients = r.projection * y;
  r.jacobian.resize(detail::parameter_count, r.coefficients.size());
  for (Eigen::Index j = 0; j < r.coefficients.size(); ++j) {
    const double h = 1e-6 * std::max(1.0, std::fabs(r.coefficients(j)));
    Eigen::VectorXd up = r.coefficients, down = r.coefficients;
    up(j) += h;
    down(j) -= h;
    r.jacobian.col(j) =
        (detail::parameters_of(up, r.design.slots) - detail::parameters_of(down, r.design.slots)) /
        (2 * h);
  }
  const auto& g = r.design.geometry;
  r.frame.reserve(g.a_i.size());
  r.readings.reserve(g.a_i.size());
  for (std::size_t i = 0; i < g.a_i.size(); ++i) {
    r.frame.emplace_back(g.a_i[i], g.a_p[i], g.a_o.empty() ? 0.0 : g.a_o[i]);
    r.readings.push_back(double(r.design.used[i]->channel[index_of(fit.axis)].count));
  }
  r.design.geometry = {};  // what the refits need of it is in the frame
  const auto [lo, hi] = std::minmax_element(y.begin(), y.end());
  r.span_mid_v = 0.5 * (*lo + *hi);
  r.span_half_v = std::max(1e-12, 0.5 * (*hi - *lo));
  return r;
}

double numerical_tolerance(double u) {
  if (!(u > 0)) return 0;
  return 0.5 * std::pow(10.0, std::floor(std::log10(u)) - 1);
}

}  // namespace calbench::calibration::detail
