#include "calbench/calibration/reproducibility.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <map>
#include <string>
#include <utility>

#include "budget_model.hpp"
#include "calbench/calibration/statistics.hpp"

namespace calbench::calibration {
namespace {

// Every budgeted quantity of a tumble budget, the SI scale factor included.
std::vector<ParameterBudget*> quantities(TumbleBudget& budget) {
  std::vector<ParameterBudget*> out;
  for (ParameterBudget& b : budget.parameters) out.push_back(&b);
  if (!budget.scale_factor_v_per_m_s2.parameter.empty())
    out.push_back(&budget.scale_factor_v_per_m_s2);
  return out;
}

const ParameterBudget* quantity(const TumbleBudget& budget, const std::string& key) {
  if (budget.scale_factor_v_per_m_s2.parameter == key) return &budget.scale_factor_v_per_m_s2;
  for (const ParameterBudget& b : budget.parameters)
    if (b.parameter == key) return &b;
  return nullptr;
}

}  // namespace

Reproducibility reproducibility_of(std::span<const double> results) {
  if (results.size() < 2)
    throw CalibrationError("reproducibility: " + std::to_string(results.size()) +
                           " mount(s), it needs at least two");
  double sum = 0;
  for (double r : results) {
    if (!std::isfinite(r))
      throw CalibrationError("reproducibility: a mount's result is not finite");
    sum += r;
  }
  Reproducibility r;
  r.mounts = results.size();
  r.mean = sum / double(r.mounts);
  double squares = 0;
  for (double x : results) squares += (x - r.mean) * (x - r.mean);
  r.std_dev = std::sqrt(squares / double(r.mounts - 1));
  r.standard_uncertainty = r.std_dev / std::sqrt(double(r.mounts));
  r.dof = double(r.mounts - 1);
  return r;
}

std::vector<std::vector<Reading>> mounts_of_axis(std::span<const Reading> rows, Axis axis) {
  std::map<double, std::size_t> seen;  // by angle: how often so far
  std::vector<std::vector<Reading>> mounts;
  for (const Reading& row : rows) {
    if (row.axis_under_test != axis || !row.angle_deg) continue;
    const std::size_t mount = seen[*row.angle_deg]++;
    if (mount >= mounts.size()) mounts.resize(mount + 1);
    mounts[mount].push_back(row);
  }
  if (mounts.size() < 2) return {};
  for (const auto& [angle, count] : seen)
    if (count != mounts.size()) return {};
  return mounts;
}

std::size_t add_reproducibility(CalibrationResult& result, std::span<const Reading> rows,
                                const CalibrationOptions& options) {
  CalibrationOptions one_mount = options;
  one_mount.monte_carlo.trials = 0;  // each mount's values are what is needed, not its interval
  std::size_t axes = 0;
  for (Axis a : all_axes) {
    auto& axis = result.axes[std::size_t(index_of(a))];
    if (!axis || !axis->budget) continue;
    const std::vector<std::vector<Reading>> mounts = mounts_of_axis(rows, a);
    if (mounts.empty()) continue;
    std::vector<TumbleBudget> per_mount;
    try {
      for (const std::vector<Reading>& mount : mounts) {
        const CalibrationResult r = calibrate(group_positions(mount), Method::tumble, one_mount);
        const auto& m = r.axes[std::size_t(index_of(a))];
        if (!m || !m->budget) break;
        per_mount.push_back(*m->budget);
      }
    } catch (const CalibrationError&) {
      per_mount.clear();  // a mount too small for the model: no term (the pooled fit stands)
    }
    if (per_mount.size() != mounts.size()) continue;
    for (ParameterBudget* b : quantities(*axis->budget)) {
      std::vector<double> values;
      for (const TumbleBudget& m : per_mount)
        if (const ParameterBudget* q = quantity(m, b->parameter)) values.push_back(q->value);
      if (values.size() != mounts.size()) continue;
      const Reproducibility r = reproducibility_of(values);
      BudgetContribution c;
      char source[160];
      std::snprintf(source, sizeof source,
                    "%s %zu mounts (standard deviation of the %zu per-mount results; the result "
                    "is their mean)",
                    reproducibility_source, r.mounts, r.mounts);
      c.source = source;
      c.kind = "A";
      c.distribution = Distribution::normal;
      c.standard_uncertainty = r.std_dev;
      c.input_unit = b->unit;
      c.sensitivity = 1 / std::sqrt(double(r.mounts));
      c.contribution = r.standard_uncertainty;
      c.dof = r.dof;
      c.note =
          "the sensor taken off and put back between the mounts; not in the Monte Carlo "
          "interval, which propagates one sweep's inputs";
      b->contributions.push_back(std::move(c));
      detail::combine(*b);  // the budget's own rule: nu_eff, k, U
    }
    ++axes;
  }
  return axes;
}

std::size_t add_reproducibility(CalibrationResult& result, std::span<const PackedReading> rows,
                                const CalibrationOptions& options) {
  // A run that measures each angle once (every run but a remounting one) is told in one pass
  // that holds nothing: the rows are unpacked only where an angle repeats.
  std::map<std::pair<int, double>, std::size_t> seen;
  bool repeats = false;
  for (const PackedReading& row : rows) {
    const Reading r = row.reading();
    if (!r.axis_under_test || !r.angle_deg) continue;
    repeats = ++seen[{index_of(*r.axis_under_test), *r.angle_deg}] > 1 || repeats;
  }
  if (!repeats) return 0;
  std::vector<Reading> unpacked;
  unpacked.reserve(rows.size());
  for (const PackedReading& row : rows) unpacked.push_back(row.reading());
  return add_reproducibility(result, unpacked, options);
}

}  // namespace calbench::calibration
