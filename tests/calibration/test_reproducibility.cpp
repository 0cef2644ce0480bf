// Issue 23 item 7: the reproducibility across mounts as a Type A term: the statistic, the
// mounts found in a run's rows, and the term in every budgeted tumble quantity of a run that
// remounts the sensor (against fits of each mount made here, independently).
#include "calbench/calibration/reproducibility.hpp"

#include <gtest/gtest.h>

#include <cmath>
#include <string>

#include "synthetic.hpp"

namespace calbench::calibration::testing {
namespace {

TEST(Reproducibility, IsTheSampleStandardDeviationOfTheMountsWithNMinusOneDof) {
  const double results[] = {1.0, 2.0, 3.0, 6.0};
  const Reproducibility r = reproducibility_of(results);
  EXPECT_EQ(r.mounts, 4u);
  EXPECT_DOUBLE_EQ(r.mean, 3.0);
  // (4 + 1 + 0 + 9) / 3
  EXPECT_DOUBLE_EQ(r.std_dev, std::sqrt(14.0 / 3.0));
  EXPECT_DOUBLE_EQ(r.standard_uncertainty, std::sqrt(14.0 / 3.0) / 2.0);
  EXPECT_DOUBLE_EQ(r.dof, 3.0);
}

TEST(Reproducibility, RefusesFewerThanTwoMountsOrANonFiniteResult) {
  const double one[] = {1.0};
  EXPECT_THROW(reproducibility_of(one), CalibrationError);
  const double bad[] = {1.0, std::nan("")};
  EXPECT_THROW(reproducibility_of(bad), CalibrationError);
}

// N mounts of a tumble of X (12 positions of 30 deg), each mount with its own misalignment and
// offset (what remounting changes), with noise.
std::vector<Reading> mounted_rows(int mounts, std::uint64_t seed) {
  NormalSource noise(seed);
  std::vector<Reading> rows;
  for (int m = 0; m < mounts; ++m) {
    TumbleTruth truth;
    truth.d_p_rad = 0.002 + 0.0007 * m * (m % 2 ? 1 : -1);
    truth.k0_g = 0.02 + 0.0003 * m;
    const auto mount = tumble_readings(truth, equal_steps_deg(12), 2e-5, &noise);
    rows.insert(rows.end(), mount.begin(), mount.end());
  }
  return rows;
}

TEST(Reproducibility, MountsAreTheRepeatedMeasurementsOfEveryAngle) {
  const std::vector<Reading> rows = mounted_rows(3, 1);
  const auto mounts = mounts_of_axis(rows, Axis::x);
  ASSERT_EQ(mounts.size(), 3u);
  for (std::size_t m = 0; m < 3; ++m) {
    ASSERT_EQ(mounts[m].size(), 12u);
    EXPECT_EQ(mounts[m][5].output[0], rows[m * 12 + 5].output[0]);
  }
  EXPECT_TRUE(mounts_of_axis(rows, Axis::y).empty()) << "an axis not measured";
  EXPECT_TRUE(mounts_of_axis(mounted_rows(1, 1), Axis::x).empty()) << "one mount";
  std::vector<Reading> uneven = rows;
  uneven.push_back(rows.front());  // one angle measured a fourth time
  EXPECT_TRUE(mounts_of_axis(uneven, Axis::x).empty());
}

TEST(Reproducibility, EveryBudgetedQuantityOfARemountedAxisGetsTheTerm) {
  const std::vector<Reading> rows = mounted_rows(3, 7);
  CalibrationOptions options;
  options.monte_carlo.trials = 0;
  CalibrationResult result = calibrate(group_positions(rows), Method::all, options);
  ASSERT_TRUE(result.axes[0] && result.axes[0]->budget);
  const TumbleBudget before = *result.axes[0]->budget;
  EXPECT_EQ(add_reproducibility(result, rows, options), 1u);
  const TumbleBudget& after = *result.axes[0]->budget;

  // Each mount fitted here on its own: the per-mount values the term must be made of.
  std::vector<TumbleBudget> mounts;
  for (int m = 0; m < 3; ++m) {
    const std::vector<Reading> mount(rows.begin() + m * 12, rows.begin() + (m + 1) * 12);
    mounts.push_back(*calibrate(group_positions(mount), Method::tumble, options).axes[0]->budget);
  }
  ASSERT_EQ(after.parameters.size(), before.parameters.size());
  std::vector<const ParameterBudget*> pairs_after, pairs_before;
  for (std::size_t i = 0; i < after.parameters.size(); ++i) {
    pairs_after.push_back(&after.parameters[i]);
    pairs_before.push_back(&before.parameters[i]);
  }
  pairs_after.push_back(&after.scale_factor_v_per_m_s2);
  pairs_before.push_back(&before.scale_factor_v_per_m_s2);
  for (std::size_t i = 0; i < pairs_after.size(); ++i) {
    const ParameterBudget& a = *pairs_after[i];
    const ParameterBudget& b = *pairs_before[i];
    SCOPED_TRACE(a.parameter);
    ASSERT_EQ(a.contributions.size(), b.contributions.size() + 1);
    const BudgetContribution& term = a.contributions.back();
    EXPECT_EQ(term.source.rfind(reproducibility_source, 0), 0u) << term.source;
    EXPECT_EQ(term.kind, "A");
    EXPECT_EQ(term.dof, 2.0);
    std::vector<double> values;
    for (const TumbleBudget& m : mounts) {
      if (m.scale_factor_v_per_m_s2.parameter == a.parameter)
        values.push_back(m.scale_factor_v_per_m_s2.value);
      for (const ParameterBudget& q : m.parameters)
        if (q.parameter == a.parameter) values.push_back(q.value);
    }
    ASSERT_EQ(values.size(), 3u);
    const double s = scatter(values);
    EXPECT_NEAR(term.standard_uncertainty, s, 1e-12 * (1 + std::fabs(s)));
    EXPECT_NEAR(term.contribution, s / std::sqrt(3.0), 1e-12 * (1 + std::fabs(s)));
    // u_c is the old one with the term added in quadrature; U follows with the new k.
    EXPECT_NEAR(a.combined_standard_uncertainty,
                std::hypot(b.combined_standard_uncertainty, s / std::sqrt(3.0)),
                1e-9 * a.combined_standard_uncertainty);
    EXPECT_NEAR(a.expanded_uncertainty, a.coverage_factor * a.combined_standard_uncertainty,
                1e-15 + 1e-12 * a.expanded_uncertainty);
  }
  // The misalignment changed between mounts: its term dominates its budget.
  for (const ParameterBudget& a : after.parameters)
    if (a.parameter == "misalignment_p_rad") {
      EXPECT_GT(a.contributions.back().contribution, 0.5 * a.combined_standard_uncertainty);
    }
}

TEST(Reproducibility, ARunWithoutRemountsIsLeftAsItIs) {
  const std::vector<Reading> rows = mounted_rows(1, 3);
  CalibrationOptions options;
  options.monte_carlo.trials = 0;
  CalibrationResult result = calibrate(group_positions(rows), Method::all, options);
  const TumbleBudget before = *result.axes[0]->budget;
  EXPECT_EQ(add_reproducibility(result, rows, options), 0u);
  EXPECT_EQ(result.axes[0]->budget->parameters.front().contributions.size(),
            before.parameters.front().contributions.size());
  EXPECT_EQ(result.axes[0]->budget->parameters.front().expanded_uncertainty,
            before.parameters.front().expanded_uncertainty);
}

}  // namespace
}  // namespace calbench::calibration::testing
