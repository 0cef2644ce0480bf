// Issue 23: one physical effect, one term; the tilt to first order; a budget for every model in
// the tumble's shape; the meter as its specifications say (linearity, autozero off, ranges).
#include <gtest/gtest.h>

#include <cmath>

#include "calbench/calibration/calibrate.hpp"
#include "calbench/calibration/result_json.hpp"
#include "synthetic.hpp"

namespace calbench::calibration {
namespace {

const BudgetContribution* find_term(const ParameterBudget& b, const std::string& starts_with) {
  for (const BudgetContribution& c : b.contributions)
    if (c.source.rfind(starts_with, 0) == 0) return &c;
  return nullptr;
}

const ParameterBudget& quantity(const std::vector<ParameterBudget>& list, const std::string& key) {
  for (const ParameterBudget& b : list)
    if (b.parameter == key) return b;
  ADD_FAILURE() << "no budget for " << key;
  static const ParameterBudget none;
  return none;
}

// The X tumble of the paper bench: 36 positions of 10 deg, 5 readings of 50 uV noise.
std::vector<Position> x_tumble(std::uint64_t seed, double angle_scatter_deg = 0) {
  testing::TumbleTruth truth;
  truth.k1_v_per_g = 1.58;
  truth.k0_g = 8.58 / 1.58;
  NormalSource noise(seed);
  std::vector<Reading> readings;
  for (double a : testing::equal_steps_deg(36)) {
    // Where the stage stopped: off the nominal angle by its scatter, the same for each reading.
    const double actual = testing::radians(a + angle_scatter_deg * noise.next());
    for (int s = 0; s < 5; ++s) {
      Reading r;
      r.axis_under_test = Axis::x;
      r.angle_deg = a;
      r.output[0] = truth.output_v(std::cos(actual), std::sin(actual)) + 50e-6 * noise.next();
      readings.push_back(r);
    }
  }
  return group_positions(readings);
}

MonteCarloOptions lpu_only() {
  MonteCarloOptions mc;
  mc.trials = 0;
  return mc;
}

TEST(OneEffectOneTerm, AngleScatterInsideTheFitResidualsIsNotAddedAgain) {
  // 1.58 V/g x 1.7e-4 rad: the angle's scatter is the residuals' largest part.
  const auto positions = x_tumble(3, 0.01);
  const TumbleFit fit = fit_tumble(positions, Axis::x);
  TypeBInputs in;
  in.angle_repeatability_deg = 0.01;
  const TumbleBudget b = tumble_budget(fit, positions, in, lpu_only());
  const ParameterBudget& k1 = quantity(b.parameters, "scale_factor_v_per_g");
  const BudgetContribution* residuals = find_term(k1, "fit residuals");
  const BudgetContribution* repeat = find_term(k1, "stage repeatability");
  ASSERT_TRUE(residuals && repeat);
  ASSERT_TRUE(residuals->counted);  // the angle scatter makes the fit's term the larger
  EXPECT_TRUE(repeat->in_type_a);
  EXPECT_FALSE(repeat->counted);
  EXPECT_GT(repeat->contribution, 0);  // shown, with its u and c
  double uc2 = 0;
  for (const BudgetContribution& c : k1.contributions)
    if (c.counted) uc2 += c.contribution * c.contribution;
  EXPECT_NEAR(k1.combined_standard_uncertainty, std::sqrt(uc2), 1e-15);
  // Without the declared repeatability the combined u is the same: the residuals held it.
  TypeBInputs undeclared = in;
  undeclared.angle_repeatability_deg = 0;
  const TumbleBudget plain = tumble_budget(fit, positions, undeclared, lpu_only());
  EXPECT_DOUBLE_EQ(quantity(plain.parameters, "scale_factor_v_per_g").combined_standard_uncertainty,
                   k1.combined_standard_uncertainty);
}

TEST(TiltToFirstOrder, ACrossAxisSensitivityCarriesTheTiltToTheBias) {
  const auto positions = x_tumble(4);
  const TumbleFit fit = fit_tumble(positions, Axis::x);
  TypeBInputs in;
  in.levelling_bound_deg = 0.5;
  const double u_tilt = 0.5 * std::numbers::pi / 180 / std::sqrt(3.0);
  // Estimated (as from the matrix model): 1 %, known to 0.1 %: sin(beta) K1 0.01 on bias_v.
  const CrossAxisSensitivity estimated{0.01, 0.001, Distribution::normal, "test"};
  const TumbleBudget b = tumble_budget(fit, positions, in, lpu_only(), estimated);
  const ParameterBudget& bias = quantity(b.parameters, "bias_v");
  const BudgetContribution* tilt = find_term(bias, "levelling of the rotation axis");
  ASSERT_TRUE(tilt);
  EXPECT_NEAR(tilt->sensitivity, 1.58 * 0.01, 1e-5);
  EXPECT_NEAR(tilt->contribution, 1.58 * 0.01 * u_tilt, 0.01 * 1.58 * 0.01 * u_tilt);
  const BudgetContribution* product = find_term(bias, "levelling x cross-axis");
  ASSERT_TRUE(product);
  EXPECT_NEAR(product->contribution, 1.58 * 0.001 * u_tilt, 0.01 * 1.58 * 0.001 * u_tilt);
  // Declared instead (a bound, sign unknown): the product of the two bounds.
  in.cross_axis_bound = 0.01;
  const TumbleBudget declared = tumble_budget(fit, positions, in, lpu_only());
  const ParameterBudget& bias_declared = quantity(declared.parameters, "bias_v");
  const BudgetContribution* declared_product = find_term(bias_declared, "levelling x cross-axis");
  ASSERT_TRUE(declared_product);
  EXPECT_NEAR(declared_product->contribution, 1.58 * 0.01 / std::sqrt(3.0) * u_tilt,
              0.01 * 1.58 * 0.01 / std::sqrt(3.0) * u_tilt);
  // The Monte Carlo draws the same first-order effect.
  MonteCarloOptions mc;
  mc.trials = 20000;
  const TumbleBudget drawn = tumble_budget(fit, positions, in, mc);
  const ParameterBudget& bias_drawn = quantity(drawn.parameters, "bias_v");
  ASSERT_TRUE(bias_drawn.monte_carlo);
  EXPECT_NEAR(bias_drawn.monte_carlo->standard_uncertainty,
              bias_drawn.combined_standard_uncertainty,
              0.05 * bias_drawn.combined_standard_uncertainty);
}

TEST(MeterAsSpecified, AutozeroOffAddsWhatTheSpecificationStatesAndSaysWhenItHolds) {
  const auto positions = x_tumble(5);
  const TumbleFit fit = fit_tumble(positions, Axis::x);
  TypeBInputs in;
  in.meter_autozero = false;
  const TumbleBudget b = tumble_budget(fit, positions, in, lpu_only());
  const ParameterBudget& bias = quantity(b.parameters, "bias_v");
  const BudgetContribution* az = find_term(bias, "meter autozero off");
  ASSERT_TRUE(az);
  // 0.0002 % of 10 V + 5 uV = 25 uV, rectangular: u = 14.43 uV, sensitivity 1 on bias_v.
  EXPECT_NEAR(az->contribution, 25e-6 / std::sqrt(3.0), 1e-9);
  EXPECT_NE(az->note.find("10 minutes"), std::string::npos);
  in.meter_autozero = true;
  EXPECT_FALSE(
      find_term(quantity(tumble_budget(fit, positions, in, lpu_only()).parameters, "bias_v"),
                "meter autozero off"));
}

TEST(MeterAsSpecified, ARangeChangeGivesEachRangeItsOwnGainAndOffset) {
  // A 0.3 V/g sensor at 1.1 V: its outputs 0.8 .. 1.4 V autorange to the 1 V range up to 1.2 V
  // and to the 10 V range above.
  SensorModel s;
  for (auto& c : s.channel) {
    c.offset_v = 1.1;
    c.sensitivity_v_per_g = 0.3;
  }
  const auto positions = group_positions(testing::three_plane_readings(s, 20e-6, 3, 8));
  const MatrixFit fit = fit_matrix(positions);
  TypeBInputs in;
  in.meter_autorange = true;
  in.meter_range_v = 10;
  const ModelBudget b = matrix_budget(fit, positions, in, lpu_only());
  const ParameterBudget& offset = quantity(b.parameters, "offset_x_v");
  const BudgetContribution* low = find_term(offset, "meter offset, u_x, 1 V range");
  const BudgetContribution* high = find_term(offset, "meter offset, u_x, 10 V range");
  ASSERT_TRUE(low && high);
  // Each range's offset: 0.0007 % of 1 V and 0.0005 % of 10 V (1 year), rectangular.
  EXPECT_NEAR(low->standard_uncertainty, 7e-6 / std::sqrt(3.0), 1e-12);
  EXPECT_NEAR(high->standard_uncertainty, 50e-6 / std::sqrt(3.0), 1e-12);
  EXPECT_GT(low->contribution, 0);
  EXPECT_GT(high->contribution, 0);
}

TEST(EveryModelHasABudget, InTheTumblesShapeUnderItsOwnObjectAndReadBack) {
  const auto positions =
      group_positions(testing::three_plane_readings(paper_example_sensor(), 60e-6, 5, 9));
  CalibrationOptions options;
  options.monte_carlo.trials = 2000;
  const CalibrationResult r = calibrate(positions, Method::all, options);
  const nlohmann::json j = to_json(r);
  const auto shaped = [&](const nlohmann::json& budget, const std::string& key) {
    ASSERT_TRUE(budget.contains(key)) << key;
    const nlohmann::json& q = budget.at(key);
    for (const char* member : {"value", "unit", "contributions", "combined", "dof", "dof_infinite",
                               "k", "k_t", "k_basis", "U", "rounded", "monte_carlo"})
      EXPECT_TRUE(q.contains(member)) << key << " lacks " << member;
    for (const nlohmann::json& row : q.at("contributions"))
      for (const char* member :
           {"source", "type", "value", "sensitivity", "contribution", "counted", "in_type_a"})
        EXPECT_TRUE(row.contains(member)) << key << " row lacks " << member;
    for (const char* member : {"local_gravity_m_s2", "gravity_source", "monte_carlo_disagrees"})
      EXPECT_TRUE(budget.contains(member)) << member;
  };
  for (const char* axis : {"X", "Y", "Z"}) {
    shaped(j["axes"][axis]["paper"]["uncertainty_budget"], "additive_v");
    shaped(j["axes"][axis]["paper"]["uncertainty_budget"], "multiplicative_v_per_g");
    shaped(j["axes"][axis]["tumble"]["uncertainty_budget"], "bias_v");
  }
  shaped(j["matrix"]["uncertainty_budget"], "sensitivity_xy_v_per_g");
  shaped(j["matrix"]["uncertainty_budget"], "offset_z_v");
  shaped(j["matrix_extended"]["uncertainty_budget"], "k2_x_g_per_g2");
  shaped(j["norm"]["uncertainty_budget"], "misalignment_yz_rad");
  shaped(j["norm"]["uncertainty_budget"], "scale_z_per_g");
  // Zero by construction is exactly 0: the meter's offset does not reach a scale factor.
  for (const nlohmann::json& row :
       j["matrix"]["uncertainty_budget"]["sensitivity_xx_v_per_g"]["contributions"])
    if (row["source"].get<std::string>().rfind("meter offset", 0) == 0) {
      EXPECT_EQ(row["sensitivity"].get<double>(), 0.0);
    }
  // A Type B-dominated quantity has nu_eff infinite: null with the flag.
  const nlohmann::json& bias = j["axes"]["X"]["tumble"]["uncertainty_budget"]["bias_v"];
  EXPECT_TRUE(bias["dof"].is_null());
  EXPECT_TRUE(bias["dof_infinite"].get<bool>());
  // Read back as it was written.
  EXPECT_EQ(to_json(calibration_from_json(j)), j);
  EXPECT_EQ(to_json(calibration_from_json_text(j.dump())), j);
  // The paper constants' values are the paper method's.
  EXPECT_DOUBLE_EQ(quantity(r.axes[0]->paper_budget->parameters, "additive_v").value,
                   r.axes[0]->paper->additive_v);
  EXPECT_DOUBLE_EQ(quantity(r.matrix_budget->parameters, "sensitivity_yz_v_per_g").value,
                   r.matrix->sensitivity_v_per_g[1][2]);
  EXPECT_DOUBLE_EQ(quantity(r.norm_budget->parameters, "scale_y_per_g").value,
                   r.norm->scale_per_g[1]);
}

}  // namespace
}  // namespace calbench::calibration
