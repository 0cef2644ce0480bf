// Issue 23, the coverage study's misses explained and fixed in the budgets (not in the study):
// the matrix models and the paper's eq. 6 counted a tilt's per-plane constants, and the angle
// scatter, inside their fit residuals; the norm model's levelling row took the slope of its
// fit at the campaign's own tilt instead of its change from a level stage.
#include <gtest/gtest.h>

#include <cmath>
#include <random>
#include <string>

#include "simulated_bench.hpp"

namespace calbench::calibration {
namespace {

constexpr double kRad = 3.14159265358979323846 / 180.0;

const BudgetContribution* row_of(const ParameterBudget& b, const std::string& contains) {
  for (const BudgetContribution& c : b.contributions)
    if (c.source.find(contains) != std::string::npos) return &c;
  return nullptr;
}

// One campaign of the simulated bench with only the tilt (fixed at tilt_deg) and the readings'
// noise, calibrated with every model's analytic budget.
CalibrationResult tilted_campaign(double tilt_deg, bool noise = true) {
  testing::BenchSettings s;
  const TypeBInputs in = testing::bench_inputs(s);
  std::mt19937_64 engine(s.seed);
  testing::Campaign c = testing::draw_campaign(s, in, engine);
  c.tilt_rad = tilt_deg * kRad;
  testing::ErrorSources sources = testing::ErrorSources::none();
  sources.tilt = true;
  sources.noise = noise;
  CalibrationOptions options;
  options.type_b = in;
  options.monte_carlo.trials = 0;
  return calibrate(group_positions(testing::campaign_readings(c, s, sources, engine)), Method::all,
                   options);
}

// With several readings per position, a matrix model's Type A term is the scatter within them:
// its residuals hold each plane's sin(beta) constant (14 mV at 0.5 deg on the channel along the
// rotation axis), which the levelling row counts, so the angle rows count as Type B and the
// offset's U is the levelling row's 95 % point, not that inflated by the residuals.
TEST(OneEffectOneTerm, MatrixModelsCountATiltOnceNotAgainInTheirResiduals) {
  const CalibrationResult r = tilted_campaign(0.3);
  for (const auto* budget : {&r.matrix_budget, &r.matrix_extended_budget}) {
    ASSERT_TRUE(budget->has_value());
    const auto all = testing::budgets_of(r);
    for (const ParameterBudget& b : (*budget)->parameters) {
      const BudgetContribution* a = row_of(b, "(Type A");
      ASSERT_NE(a, nullptr) << b.parameter;
      EXPECT_EQ(a->source.rfind("scatter within positions", 0), 0u) << b.parameter;
      const BudgetContribution* repeat = row_of(b, "stage repeatability");
      ASSERT_NE(repeat, nullptr) << b.parameter;
      EXPECT_TRUE(repeat->counted) << b.parameter;
      EXPECT_FALSE(repeat->in_type_a) << b.parameter;
    }
    const ParameterBudget& offset = (*budget)->parameters[0];
    ASSERT_EQ(offset.parameter, "offset_x_v");
    const BudgetContribution* tilt = row_of(offset, "levelling");
    ASSERT_NE(tilt, nullptr);
    // A rectangular term of half-width |c| a dominating: its 95 % point is 0.95 |c| a.
    const double half_width = std::fabs(tilt->sensitivity) * 0.5 * kRad;
    EXPECT_GT(half_width, 1e-3);
    EXPECT_LT(offset.expanded_uncertainty, 0.97 * half_width);
  }
}

// eq. 6 reads the two peaks, where an angle error moves the output by second order only: its
// budget's angle rows have c near 0 there, and its Type A is the readings' scatter, not the
// tumble residuals that hold every position's angle scatter.
TEST(OneEffectOneTerm, ThePapersEquationSixDoesNotCarryTheAngleScatterOfEveryPosition) {
  const CalibrationResult r = tilted_campaign(0.0);
  ASSERT_TRUE(r.axes[0] && r.axes[0]->paper_budget);
  const ParameterBudget& c = r.axes[0]->paper_budget->parameters[1];
  ASSERT_EQ(c.parameter, "multiplicative_v_per_g");
  const BudgetContribution* a = row_of(c, "(Type A");
  ASSERT_NE(a, nullptr);
  EXPECT_EQ(a->source.rfind("scatter within positions", 0), 0u);
  const BudgetContribution* repeat = row_of(c, "stage repeatability");
  ASSERT_NE(repeat, nullptr);
  EXPECT_TRUE(repeat->counted);
  // d output / d angle at the peaks is K1 d_p (1 % of K1), over two positions at c = 1/2.
  EXPECT_LT(repeat->sensitivity, 0.05);
}

// The norm model reads |f| = 1 whatever the tilt: the levelling row is the model's change from a
// level stage. Taken at the campaign's own tilt, it was the slope there, K1 beta_0 larger
// (0.014 V/g per rad at 0.5 deg, against a true 3e-4), which inflated the scales' U.
TEST(TiltToFirstOrder, TheNormModelsLevellingRowIsItsChangeFromALevelStage) {
  const CalibrationResult level = tilted_campaign(0.0);
  ASSERT_TRUE(level.norm);
  for (double tilt_deg : {-0.5, 0.5}) {
    const CalibrationResult r = tilted_campaign(tilt_deg);
    ASSERT_TRUE(r.norm && r.norm_budget);
    for (int axis = 0; axis < 3; ++axis) {
      const ParameterBudget& scale = r.norm_budget->parameters[std::size_t(3 + axis)];
      const double actual_slope =
          (r.norm->scale_per_g[std::size_t(axis)] - level.norm->scale_per_g[std::size_t(axis)]) /
          (tilt_deg * kRad);
      const BudgetContribution* tilt = row_of(scale, "levelling");
      ASSERT_NE(tilt, nullptr) << scale.parameter;
      // The row's first-order part against the actual slope: within a tenth of u_c over the
      // levelling's u.
      EXPECT_LE(std::fabs(tilt->sensitivity - actual_slope) * tilt->standard_uncertainty,
                0.1 * scale.combined_standard_uncertainty)
          << scale.parameter << " at " << tilt_deg << " deg: c " << tilt->sensitivity
          << ", actual slope " << actual_slope;
    }
  }
}

// bench_budget_coverage --sources sets each error source's effect alone against its budget
// rows: the sources applied one at a time to the same draws as the campaign's (a copy of the
// engine), their effects on a model linear in the outputs sum to the campaign's whole error.
TEST(SimulatedBench, EachErrorSourceAloneIsItsShareOfTheCampaignsOwnDraws) {
  testing::BenchSettings s;
  const TypeBInputs in = testing::bench_inputs(s);
  std::mt19937_64 engine(s.seed);
  const testing::Campaign c = testing::draw_campaign(s, in, engine);
  const std::mt19937_64 realisation = engine;
  const auto noisy = testing::campaign_readings(c, s, true, engine);
  {
    std::mt19937_64 same = realisation;
    const auto again = testing::campaign_readings(c, s, {}, {}, same);
    ASSERT_EQ(again.size(), noisy.size());
    for (std::size_t i = 0; i < noisy.size(); ++i)
      for (std::size_t ch = 0; ch < 3; ++ch)
        ASSERT_EQ(again[i].output[ch], noisy[i].output[ch]) << i;
  }
  CalibrationOptions options;
  options.type_b = in;
  options.uncertainty_budget = false;
  const auto sensitivities = [&](const std::vector<Reading>& readings) {
    const CalibrationResult r = calibrate(group_positions(readings), Method::matrix, options);
    EXPECT_TRUE(r.matrix);
    return r.matrix ? r.matrix->sensitivity_v_per_g : std::array<std::array<double, 3>, 3>{};
  };
  const auto truth = sensitivities(testing::campaign_readings(c, s, false, engine));
  const auto all = sensitivities(noisy);
  std::array<std::array<double, 3>, 3> sum{};
  for (int source = 0; source < 4; ++source) {
    testing::ErrorSources alone = testing::ErrorSources::none();
    (source == 0   ? alone.meter
     : source == 1 ? alone.angles
     : source == 2 ? alone.tilt
                   : alone.noise) = true;
    std::mt19937_64 same = realisation;
    const auto readings = testing::campaign_readings(c, s, {}, alone, same);
    // The noise drawn and not applied keeps the readings of a position, all equal.
    ASSERT_EQ(readings.size(), noisy.size());
    const auto one = sensitivities(readings);
    for (std::size_t i = 0; i < 3; ++i)
      for (std::size_t k = 0; k < 3; ++k) sum[i][k] += one[i][k] - truth[i][k];
  }
  for (std::size_t i = 0; i < 3; ++i)
    for (std::size_t k = 0; k < 3; ++k) {
      const double error = all[i][k] - truth[i][k];
      EXPECT_GT(std::fabs(error), 1e-7) << i << k;
      // Exact but for the tilt's cos(beta) (second order, 4e-5 at 0.5 deg) and rounding.
      EXPECT_NEAR(sum[i][k], error, 1e-3 * std::fabs(error) + 1e-9) << i << k;
    }
}

// The matrix models' rows, source by source, against the spread of that source's effect alone
// over campaigns (issue 23: sensitivity_yx covered 0.980 over the first 300 campaigns of seed 23,
// 0.971 over 900; a row of the wrong channel, counted twice or of the wrong size shows here as a
// ratio away from 1). The bound is 3.5 times the ratio's sampling spread 1 / sqrt(2 N) and
// checks only the sources that make a tenth of u_c or more.
TEST(MatrixBudget, EachSourcesRowsHoldTheSpreadOfItsEffectAlone) {
  testing::BenchSettings s;
  s.campaigns = 60;
  const auto spreads = testing::source_spreads(s, "matrix", Method::matrix);
  const double bound = 3.5 / std::sqrt(2.0 * s.campaigns);
  int checked = 0;
  for (const auto& [key, by_source] : spreads) {
    const double u2_all = by_source.at("all").u2;
    for (const auto& [source, spread] : by_source) {
      if (source == "rest") {
        // The matrix models are linear in the outputs: the sources' effects add up.
        EXPECT_LE(std::sqrt(spread.error2), 1e-3 * std::sqrt(u2_all)) << key;
        continue;
      }
      if (spread.u2 < 0.01 * u2_all) continue;
      EXPECT_EQ(spread.campaigns, s.campaigns) << key << " " << source;
      EXPECT_NEAR(std::sqrt(spread.error2 / spread.u2), 1.0, bound) << key << " " << source;
      ++checked;
    }
  }
  EXPECT_GE(checked, 2 * 24);  // both models' 12 values, every one at least "all" and the noise
}

}  // namespace
}  // namespace calbench::calibration
