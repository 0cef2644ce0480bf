#include "calbench/calibration/drift.hpp"

#include <algorithm>
#include <cmath>
#include <string>

namespace calbench::calibration {

Agreement agreement(double latest, double latest_expanded_u, double previous,
                    double previous_expanded_u) {
  Agreement a;
  if (!std::isfinite(latest) || !std::isfinite(previous)) {
    a.not_determined = "a value is not finite";
    return a;
  }
  if (!std::isfinite(latest_expanded_u) || !std::isfinite(previous_expanded_u) ||
      latest_expanded_u < 0 || previous_expanded_u < 0) {
    a.not_determined = "an expanded uncertainty U is negative or not finite";
    return a;
  }
  const double combined = std::hypot(latest_expanded_u, previous_expanded_u);
  if (combined == 0) {
    a.not_determined = "both expanded uncertainties U are zero";
    return a;
  }
  a.en = (latest - previous) / combined;
  a.agrees = std::abs(*a.en) <= 1.0;
  return a;
}

namespace {

// Why a point cannot enter the weighted line, "" when it can.
std::string unusable(const DatedValue& p, std::size_t index) {
  const std::string which = "calibration " + std::to_string(index + 1);
  if (!std::isfinite(p.time_s)) return which + " has no finite time";
  if (!std::isfinite(p.value)) return which + " has no finite value";
  if (!std::isfinite(p.u) || p.u <= 0)
    return which + " has no positive standard uncertainty u (its weight 1/u^2 does not exist)";
  return "";
}

}  // namespace

Drift drift_per_year(std::span<const DatedValue> history) {
  Drift d;
  d.points = history.size();
  if (history.size() < 2) {
    d.not_determined = "a drift needs at least 2 calibrations, there " +
                       std::string(history.size() == 1 ? "is 1" : "are 0");
    return d;
  }
  for (std::size_t i = 0; i < history.size(); ++i)
    if (auto why = unusable(history[i], i); !why.empty()) {
      d.not_determined = std::move(why);
      return d;
    }
  // Times in years from the first point, so that the sums do not lose digits to a large epoch.
  const double t0_s = history.front().time_s;
  double first_s = t0_s, last_s = t0_s;
  double sum_w = 0, sum_wt = 0, sum_wy = 0;
  for (const DatedValue& p : history) {
    const double w = 1.0 / (p.u * p.u);
    const double t = (p.time_s - t0_s) / seconds_per_year;
    sum_w += w;
    sum_wt += w * t;
    sum_wy += w * p.value;
    first_s = std::min(first_s, p.time_s);
    last_s = std::max(last_s, p.time_s);
  }
  d.span_years = (last_s - first_s) / seconds_per_year;
  const double mean_t = sum_wt / sum_w;
  const double mean_y = sum_wy / sum_w;
  double sum_wtt = 0, sum_wty = 0;
  for (const DatedValue& p : history) {
    const double w = 1.0 / (p.u * p.u);
    const double dt = (p.time_s - t0_s) / seconds_per_year - mean_t;
    sum_wtt += w * dt * dt;
    sum_wty += w * dt * (p.value - mean_y);
  }
  if (!(sum_wtt > 0) || d.span_years == 0) {
    d.not_determined =
        "every calibration is at the same time: there is no span to measure a "
        "change over";
    return d;
  }
  const double slope = sum_wty / sum_wtt;
  d.per_year = slope;
  d.u_per_year = std::sqrt(1.0 / sum_wtt);
  if (history.size() > 2) {
    double chi2 = 0;
    for (const DatedValue& p : history) {
      const double dt = (p.time_s - t0_s) / seconds_per_year - mean_t;
      const double r = (p.value - mean_y - slope * dt) / p.u;
      chi2 += r * r;
    }
    d.reduced_chi_square = chi2 / double(history.size() - 2);
  }
  return d;
}

}  // namespace calbench::calibration
