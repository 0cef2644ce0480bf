// The tumble budget's Monte Carlo through the fixed estimator against the per-position draws it
// replaces on large sweeps: the same u and 95 % interval to the Monte Carlo's numerical
// tolerance (JCGM 101 7.9), and the automatic choice between them.
#include <gtest/gtest.h>

#include <cmath>
#include <string>
#include <vector>

#include "calbench/calibration/calibrate.hpp"
#include "calbench/calibration/uncertainty.hpp"
#include "synthetic.hpp"

namespace calbench::calibration {
namespace {

// Axis X turned through `count` equal steps, `samples` readings each with 80 uV of noise:
// K1 = 1.58 V/g, bias 8.58 V, K2 = 0.002, a misalignment of 1 mrad.
std::vector<Position> sweep(int count, int samples, std::uint64_t seed) {
  testing::TumbleTruth truth;
  truth.k1_v_per_g = 1.58;
  truth.k0_g = 8.58 / 1.58;
  truth.k2_g_per_g2 = 0.002;
  truth.d_p_rad = 1e-3;
  NormalSource noise(seed);
  std::vector<Reading> readings;
  for (double a : testing::equal_steps_deg(count))
    for (int s = 0; s < samples; ++s) {
      Reading r;
      r.axis_under_test = Axis::x;
      r.angle_deg = a;
      r.output[0] = truth.output_v(std::cos(testing::radians(a)), std::sin(testing::radians(a))) +
                    80e-6 * noise.next();
      readings.push_back(r);
    }
  return group_positions(readings);
}

// A stage whose per-position errors count: a coarse encoder and a wide in-position window,
// besides the meter's and the levelling's systematic errors.
TypeBInputs coarse_stage() {
  TypeBInputs in;
  in.encoder_resolution_deg = 0.02;
  in.angle_tolerance_deg = 0.01;
  in.angle_repeatability_deg = 0.003;
  in.levelling_bound_deg = 0.05;
  in.meter_nplc = 1;
  return in;
}

TumbleBudget budget(const std::vector<Position>& positions, const TypeBInputs& in,
                    MonteCarloMethod method, std::size_t trials) {
  MonteCarloOptions mc;
  mc.trials = trials;
  mc.method = method;
  return tumble_budget(fit_tumble(positions, Axis::x), positions, in, mc);
}

TEST(MonteCarloMethods, ThroughTheEstimatorAgreesWithPerPositionDrawsToTheNumericalTolerance) {
  const auto positions = sweep(120, 3, 5);
  const std::size_t old_trials = 100000, new_trials = 1000000;
  const TumbleBudget per_position =
      budget(positions, coarse_stage(), MonteCarloMethod::per_position, old_trials);
  const TumbleBudget through =
      budget(positions, coarse_stage(), MonteCarloMethod::through_estimator, new_trials);
  ASSERT_EQ(per_position.parameters.size(), through.parameters.size());
  for (std::size_t i = 0; i < through.parameters.size(); ++i) {
    const ParameterBudget& a = per_position.parameters[i];
    const ParameterBudget& b = through.parameters[i];
    SCOPED_TRACE(a.parameter);
    ASSERT_TRUE(a.monte_carlo && b.monte_carlo);
    const MonteCarloSummary& x = *a.monte_carlo;
    const MonteCarloSummary& y = *b.monte_carlo;
    EXPECT_EQ(x.trials, old_trials);
    EXPECT_EQ(y.trials, new_trials);
    // The numerical tolerance of u (2 significant digits), plus three times the sampling error
    // of the difference of the two estimates: of u, u / sqrt(2 M) each; of a 2.5 % or 97.5 %
    // point of a near-normal output, 2.7 u / sqrt(M) each.
    const double u = a.combined_standard_uncertainty;
    const double tolerance = x.tolerance;
    EXPECT_GT(tolerance, 0);
    const double sd_u =
        u * std::sqrt(1.0 / (2.0 * double(old_trials)) + 1.0 / (2.0 * double(new_trials)));
    const double sd_end = 2.7 * u * std::sqrt(1.0 / double(old_trials) + 1.0 / double(new_trials));
    EXPECT_NEAR(y.standard_uncertainty, x.standard_uncertainty, tolerance + 3 * sd_u);
    EXPECT_NEAR(y.mean, x.mean, tolerance + 3 * sd_u);
    EXPECT_NEAR(y.low_95, x.low_95, tolerance + 3 * sd_end);
    EXPECT_NEAR(y.high_95, x.high_95, tolerance + 3 * sd_end);
  }
}

// The same summary of every parameter: the same draws.
void expect_same_draws(const TumbleBudget& a, const TumbleBudget& b) {
  ASSERT_EQ(a.parameters.size(), b.parameters.size());
  for (std::size_t i = 0; i < a.parameters.size(); ++i) {
    SCOPED_TRACE(a.parameters[i].parameter);
    const MonteCarloSummary& x = *a.parameters[i].monte_carlo;
    const MonteCarloSummary& y = *b.parameters[i].monte_carlo;
    EXPECT_EQ(x.standard_uncertainty, y.standard_uncertainty);
    EXPECT_EQ(x.low_95, y.low_95);
    EXPECT_EQ(x.high_95, y.high_95);
  }
}

TEST(MonteCarloMethods, AutomaticDrawsSmallSweepsPerPositionAndLargeOnesThroughTheEstimator) {
  // 36 positions (the paper's sweep): each position drawn, the numbers of the per-position
  // Monte Carlo to the last digit.
  const auto few = sweep(36, 3, 9);
  const TumbleBudget automatic_few =
      budget(few, coarse_stage(), MonteCarloMethod::automatic, 20000);
  const TumbleBudget per_position_few =
      budget(few, coarse_stage(), MonteCarloMethod::per_position, 20000);
  // 3000 positions of a stage whose per-position sums are normal to well within a tenth of the
  // tolerance: through the estimator.
  const auto many = sweep(3000, 1, 9);
  const TumbleBudget automatic_many =
      budget(many, coarse_stage(), MonteCarloMethod::automatic, 20000);
  const TumbleBudget through_many =
      budget(many, coarse_stage(), MonteCarloMethod::through_estimator, 20000);
  expect_same_draws(automatic_few, per_position_few);
  expect_same_draws(automatic_many, through_many);
}

// The three-axis models' budgets of a campaign of `per_axis` positions a plane (3 readings
// each, sample means as the daemon's rows), their Monte Carlo of 2000 trials drawn `method`'s
// way.
std::vector<const ModelBudget*> model_budgets(const CalibrationResult& r) {
  return {&*r.matrix_budget, &*r.matrix_extended_budget, &*r.norm_budget};
}

CalibrationResult campaign(int per_axis, MonteCarloMethod method) {
  const std::vector<Reading> readings =
      testing::three_plane_readings(testing::k2_sensor(), 80e-6, 3, 17, per_axis);
  CalibrationOptions options;
  options.type_b = coarse_stage();
  options.monte_carlo.trials = 2000;
  options.monte_carlo.method = method;
  return calibrate(group_positions(testing::as_sample_means(readings)), Method::all, options);
}

TEST(MonteCarloMethods, ModelsRefitSmallCampaignsAndSumLargeOnesMeterErrorsThroughTheirEffects) {
  // 36 positions a plane (108 points): every trial refits the model, as per_position does.
  const CalibrationResult automatic_few = campaign(36, MonteCarloMethod::automatic);
  const CalibrationResult per_position_few = campaign(36, MonteCarloMethod::per_position);
  // 120 a plane (360 points): the meters' errors summed through their effects, as
  // through_estimator does, and within a tenth of the numerical tolerance of the refits' figures
  // (the same draws).
  const CalibrationResult automatic_many = campaign(120, MonteCarloMethod::automatic);
  const CalibrationResult through_many = campaign(120, MonteCarloMethod::through_estimator);
  const CalibrationResult per_position_many = campaign(120, MonteCarloMethod::per_position);
  const auto same = [](const CalibrationResult& a, const CalibrationResult& b) {
    const auto x = model_budgets(a), y = model_budgets(b);
    for (std::size_t m = 0; m < x.size(); ++m)
      for (std::size_t k = 0; k < x[m]->parameters.size(); ++k) {
        const MonteCarloSummary& p = *x[m]->parameters[k].monte_carlo;
        const MonteCarloSummary& q = *y[m]->parameters[k].monte_carlo;
        const std::string& key = x[m]->parameters[k].parameter;
        EXPECT_EQ(p.standard_uncertainty, q.standard_uncertainty) << key;
        EXPECT_EQ(p.mean, q.mean) << key;
        EXPECT_EQ(p.low_95, q.low_95) << key;
        EXPECT_EQ(p.high_95, q.high_95) << key;
      }
  };
  same(automatic_few, per_position_few);
  same(automatic_many, through_many);
  const auto x = model_budgets(automatic_many), y = model_budgets(per_position_many);
  std::size_t moved = 0, compared = 0;
  for (std::size_t m = 0; m < x.size(); ++m)
    for (std::size_t k = 0; k < x[m]->parameters.size(); ++k) {
      const MonteCarloSummary& p = *x[m]->parameters[k].monte_carlo;
      const MonteCarloSummary& q = *y[m]->parameters[k].monte_carlo;
      const double allowed = 0.1 * q.tolerance;
      const std::string& key = x[m]->parameters[k].parameter;
      EXPECT_NEAR(p.standard_uncertainty, q.standard_uncertainty, allowed) << key;
      EXPECT_NEAR(p.mean, q.mean, allowed) << key;
      EXPECT_NEAR(p.low_95, q.low_95, allowed) << key;
      EXPECT_NEAR(p.high_95, q.high_95, allowed) << key;
      EXPECT_EQ(p.agrees_with_lpu, q.agrees_with_lpu) << key;
      moved += p.low_95 != q.low_95 || p.high_95 != q.high_95 ? 1 : 0;
      ++compared;
    }
  EXPECT_GT(compared, 30u);
  EXPECT_GT(moved, 0u) << "the large campaign's trials refitted every point";
}

}  // namespace
}  // namespace calbench::calibration
