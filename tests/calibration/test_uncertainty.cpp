// Issue 11, part 1: the uncertainty budget (GUM, JCGM 100; Monte Carlo, JCGM 101), the 34401A's
// specifications as Type B inputs, coverage factors and GUM 7.2.6 rounding. Numbers are worked
// by hand in the comments.
#include <gtest/gtest.h>

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdint>
#include <cstdio>
#include <limits>
#include <map>
#include <set>
#include <vector>

#include "calbench/calibration/calibrate.hpp"
#include "calbench/calibration/statistics.hpp"
#include "calbench/calibration/uncertainty.hpp"
#include "simulated_bench.hpp"
#include "synthetic.hpp"

namespace calbench::calibration {
namespace {

// The bounded coverage study's size (test time, not a target: the benchmark is the study).
constexpr int kBoundedCampaigns = 40;
constexpr std::size_t kBoundedTrials = 1000;

const BudgetContribution& term(const ParameterBudget& b, const std::string& starts_with) {
  for (const BudgetContribution& c : b.contributions)
    if (c.source.rfind(starts_with, 0) == 0) return c;
  ADD_FAILURE() << "no contribution " << starts_with << " in " << b.parameter;
  static const BudgetContribution none;
  return none;
}

const ParameterBudget& parameter(const TumbleBudget& t, const std::string& key) {
  for (const ParameterBudget& b : t.parameters)
    if (b.parameter == key) return b;
  ADD_FAILURE() << "no budget for " << key;
  static const ParameterBudget none;
  return none;
}

TEST(Statistics, CoverageFactorsAreStudentQuantiles) {
  // GUM table G.2 (95.45 % there); the 95 % quantiles: t(10) = 2.2281, t(29) = 2.0452.
  EXPECT_NEAR(coverage_factor(10), 2.228139, 1e-5);
  EXPECT_NEAR(coverage_factor(29), 2.045230, 1e-5);
  EXPECT_NEAR(coverage_factor(infinite_dof), 1.959964, 1e-5);
  EXPECT_NEAR(coverage_factor(1), 12.7062, 1e-3);
  EXPECT_NEAR(chi_square_cdf(18.307, 10), 0.95, 1e-4);
  EXPECT_NEAR(f_cdf(2.978, 10, 10), 0.95, 1e-3);
  EXPECT_NEAR(student_t_cdf(-2.228139, 10), 0.025, 1e-6);
  // Welch-Satterthwaite: u = 3 (nu 4) and 4 (infinite): u_c = 5, nu = 625 / (81 / 4) = 30.86.
  const double u[] = {3, 4}, nu[] = {4, infinite_dof};
  EXPECT_NEAR(welch_satterthwaite(u, nu, 2), 625.0 / (81.0 / 4.0), 1e-9);
}

TEST(Rounding, GumRoundsUncertaintyToTwoDigitsAndTheValueToTheSamePlace) {
  // 8.57998 V, u = 0.00034 V -> 8.57998(34): u's last digit is the 1e-5 place, and so is the
  // value's (calibration-models.md writes 8.58000(34), which rounds the value one place more).
  RoundedResult r = round_gum(8.57998, 0.00034);
  EXPECT_EQ(r.value, "8.57998");
  EXPECT_EQ(r.uncertainty, "0.00034");
  EXPECT_EQ(r.decimal_exponent, -5);
  // The "8.57998 +/- 1.2e-05" and "1.62 +/- 0.00015".
  r = round_gum(8.57998, 1.2e-5);
  EXPECT_EQ(r.value, "8.579980");
  EXPECT_EQ(r.uncertainty, "0.000012");
  r = round_gum(1.62, 0.00015);
  EXPECT_EQ(r.value, "1.62000");
  EXPECT_EQ(r.uncertainty, "0.00015");
  // A carry to the next digit: 0.000996 is 0.0010 (two digits), the value to 1e-4.
  r = round_gum(1.583456, 0.000996);
  EXPECT_EQ(r.uncertainty, "0.0010");
  EXPECT_EQ(r.value, "1.5835");
  r = round_gum(12345.6, 234);
  EXPECT_EQ(r.value, "12350");
  EXPECT_EQ(r.uncertainty, "230");
  r = round_gum(-0.0021234, 0.000046);
  EXPECT_EQ(r.value, "-0.002123");
  EXPECT_EQ(r.uncertainty, "0.000046");
}

// round_gum writes its digits with std::to_chars; what it wrote before with snprintf, and what
// printf's "%.*f" and "%.6g" write (the "C" locale) are the oracle: values and uncertainties of
// every magnitude, signs, zeros, ties at the rounding place, subnormals and non-finite ones.
TEST(Rounding, TheDigitsArePrintfsForAnyValueAndUncertainty) {
  const auto by_printf = [](double value, double u) {
    RoundedResult r;
    char buffer[64];
    if (!(u > 0) || !std::isfinite(u)) {
      std::snprintf(buffer, sizeof buffer, "%.6g", value);
      r.value = buffer;
      r.uncertainty = "0";
      return r;
    }
    int exponent = int(std::floor(std::log10(u))) - 1;
    if (std::round(u / std::pow(10.0, exponent)) >= 100) ++exponent;
    r.decimal_exponent = exponent;
    const double quantum = std::pow(10.0, exponent);
    const double u_rounded = std::round(u / quantum) * quantum;
    const double v_rounded = std::round(value / quantum) * quantum;
    const int decimals = std::max(0, -exponent);
    std::snprintf(buffer, sizeof buffer, "%.*f", decimals, v_rounded == 0 ? 0.0 : v_rounded);
    r.value = buffer;
    std::snprintf(buffer, sizeof buffer, "%.*f", decimals, u_rounded);
    r.uncertainty = buffer;
    return r;
  };
  std::vector<double> values = {0.0,
                                -0.0,
                                1.0,
                                -1.0,
                                0.5,
                                2.5,
                                8.58,
                                1.58,
                                -1.2345e-7,
                                12345.678,
                                1e300,
                                -1e300,
                                5e-324,
                                1e-310,
                                0.00105,
                                0.00115,
                                1.25e-3,
                                9.995,
                                1e15,
                                123456789012345678.0,
                                std::numeric_limits<double>::infinity(),
                                std::numeric_limits<double>::quiet_NaN(),
                                std::numeric_limits<double>::max()};
  std::vector<double> uncertainties = {0.0,
                                       -1.0,
                                       1e-320,
                                       1e-300,
                                       1e-12,
                                       3.4e-4,
                                       0.000995,
                                       0.00099,
                                       0.05,
                                       0.5,
                                       0.95,
                                       1.0,
                                       9.95,
                                       234.0,
                                       1e15,
                                       1e300,
                                       std::numeric_limits<double>::infinity(),
                                       std::numeric_limits<double>::quiet_NaN()};
  // And pseudo-random ones over 60 decades (a fixed generator: the same cases every run).
  std::uint64_t state = 42;
  const auto next = [&] {
    state = state * 6364136223846793005ULL + 1442695040888963407ULL;
    return double(state >> 11) / double(1ULL << 53);
  };
  for (int i = 0; i < 2000; ++i) {
    values.push_back((next() - 0.5) * std::pow(10.0, std::floor(next() * 60 - 30)));
    uncertainties.push_back(next() * std::pow(10.0, std::floor(next() * 60 - 32)));
  }
  int compared = 0;
  for (std::size_t i = 0; i < values.size(); ++i)
    for (std::size_t j = 0; j < uncertainties.size(); ++j) {
      if (i >= 23 && j >= 18 && i != j) continue;  // the random ones in pairs
      const RoundedResult ours = round_gum(values[i], uncertainties[j]);
      const RoundedResult oracle = by_printf(values[i], uncertainties[j]);
      ASSERT_EQ(ours.value, oracle.value) << values[i] << " +/- " << uncertainties[j];
      ASSERT_EQ(ours.uncertainty, oracle.uncertainty) << values[i] << " +/- " << uncertainties[j];
      ++compared;
    }
  EXPECT_GT(compared, 2000);
}

TEST(TypeB, Hp34401aTablesAndNormalGravity) {
  const DcAccuracy y1 = hp34401a_dc_accuracy(10, SpecInterval::year_1);
  EXPECT_DOUBLE_EQ(y1.reading_fraction, 35e-6);
  EXPECT_DOUBLE_EQ(y1.range_fraction, 5e-6);
  // At 8.6 V over 1 year: 0.000301 + 0.000050 V = 0.35 mV (calibration-models.md).
  EXPECT_NEAR(y1.reading_fraction * 8.6 + y1.range_fraction * 10, 0.000351, 1e-9);
  const DcAccuracy h24 = hp34401a_dc_accuracy(10, SpecInterval::hours_24);
  EXPECT_DOUBLE_EQ(h24.reading_fraction, 15e-6);
  EXPECT_DOUBLE_EQ(h24.range_fraction, 4e-6);
  // The gain verification limits of the User's Guide: 1 V range at 1 V, 90 days: +/- 37 uV.
  const DcAccuracy d90 = hp34401a_dc_accuracy(1, SpecInterval::days_90);
  EXPECT_NEAR(d90.reading_fraction * 1 + d90.range_fraction * 1, 37e-6, 1e-12);
  EXPECT_THROW(hp34401a_dc_accuracy(5, SpecInterval::year_1), CalibrationError);
  EXPECT_DOUBLE_EQ(hp34401a_noise_adder_v(10, 10), 0);
  EXPECT_NEAR(hp34401a_noise_adder_v(10, 1), 1e-5 * 10 + 20e-6, 1e-15);
  EXPECT_NEAR(hp34401a_noise_adder_v(10, 0.02), 1e-4 * 10 + 20e-6, 1e-15);
  EXPECT_NEAR(hp34401a_resolution_v(10, 10), 10e-6, 1e-15);
  EXPECT_NEAR(hp34401a_resolution_v(10, 0.02), 1e-3, 1e-15);
  EXPECT_THROW(hp34401a_resolution_v(10, 2), CalibrationError);
  // GRS 80 normal gravity: 9.780327 at the equator, 9.832186 at the poles, 9.806199 at 45 deg.
  EXPECT_NEAR(normal_gravity_m_s2(0, 0), 9.780327, 1e-6);
  EXPECT_NEAR(normal_gravity_m_s2(90, 0), 9.780327 * 1.0053024, 1e-6);
  EXPECT_NEAR(normal_gravity_m_s2(45, 0), 9.780327 * (1 + 0.0053024 * 0.5 - 0.0000058), 1e-9);
  EXPECT_NEAR(normal_gravity_m_s2(45, 100) - normal_gravity_m_s2(45, 0), -3.086e-4, 1e-12);
  // Outside 18..28 deg C the temperature coefficient adds: 3 deg beyond at 31 deg C.
  TypeBInputs hot;
  hot.temperature_c = 31;
  EXPECT_NEAR(hot.accuracy().reading_fraction, 35e-6 + 3 * 5e-6, 1e-15);
  EXPECT_NEAR(hot.accuracy().range_fraction, 5e-6 + 3 * 1e-6, 1e-15);
}

// The paper bench's X axis: 36 positions of 10 deg, 5 readings each with 50 uV of noise,
// K1 = 1.58 V/g, bias 8.58 V, K2 = 0.002.
std::vector<Reading> paper_bench_readings(std::uint64_t seed, double noise_v = 50e-6) {
  testing::TumbleTruth truth;
  truth.k1_v_per_g = 1.58;
  truth.k0_g = 8.58 / 1.58;
  truth.k2_g_per_g2 = 0.002;
  NormalSource noise(seed);
  std::vector<Reading> readings;
  for (double a : testing::equal_steps_deg(36))
    for (int s = 0; s < 5; ++s) {
      Reading r;
      r.axis_under_test = Axis::x;
      r.angle_deg = a;
      r.output[0] = truth.output_v(std::cos(testing::radians(a)), std::sin(testing::radians(a))) +
                    noise_v * noise.next();
      readings.push_back(r);
    }
  return readings;
}

TypeBInputs paper_bench_inputs() {
  TypeBInputs in;  // 34401A, 10 V range, 1 year, NPLC 10
  in.encoder_resolution_deg = 0.001;
  in.levelling_bound_deg = 0.05;
  in.levelling_source = "spirit level, 0.05 deg";
  in.local_gravity_m_s2 = 9.8105;
  in.local_gravity_u_m_s2 = 1e-5;
  in.gravity_source = "national gravity survey";
  return in;
}

TEST(TumbleBudget, WorkedExampleOnThePaperBenchTheMeterDominates) {
  const auto positions = group_positions(paper_bench_readings(7));
  const TumbleFit fit = fit_tumble(positions, Axis::x);
  const TumbleBudget budget = tumble_budget(fit, positions, paper_bench_inputs());

  // Bias: the meter's gain error scales the 8.58 V output: u = 8.58 x 35e-6 / sqrt(3) =
  // 173.38 uV; its offset error 0.0005 % of 10 V: u = 50 uV / sqrt(3) = 28.87 uV; the fit's
  // Type A sqrt(3/36) x 25 uV = 7.4 uV. u_c = sqrt(173.38^2 + 28.87^2 + 7.4^2) = 175.9 uV.
  // The sum is nearly that of two rectangular terms (half-widths a = 300.3 uV, b = 50 uV), a
  // trapezoid whose 95 % point is a + b - sqrt(0.2 a b) = 295.5 uV: U = 295.5 uV, k = 1.68
  // (k = 1.96 of a normal would cover 99.8 % here).
  const ParameterBudget& bias = parameter(budget, "bias_v");
  EXPECT_NEAR(term(bias, "meter gain").contribution, 8.58 * 35e-6 / std::sqrt(3.0), 0.2e-6);
  EXPECT_NEAR(term(bias, "meter gain").sensitivity, 8.58, 0.01);
  EXPECT_NEAR(term(bias, "meter offset").contribution, 50e-6 / std::sqrt(3.0), 1e-9);
  EXPECT_NEAR(term(bias, "meter offset").sensitivity, 1.0, 1e-6);
  for (const BudgetContribution& c : bias.contributions) {
    if (c.counted && c.source.rfind("meter gain", 0) != 0) {
      EXPECT_LT(c.contribution, term(bias, "meter gain").contribution) << c.source;
    }
  }
  EXPECT_NEAR(bias.combined_standard_uncertainty, 175.9e-6, 1.0e-6);
  EXPECT_GT(bias.effective_dof, 1000);
  EXPECT_NEAR(bias.t_coverage_factor, 1.96, 0.005);
  const double a = 8.58 * 35e-6, b = 50e-6;
  EXPECT_NEAR(bias.expanded_uncertainty, a + b - std::sqrt(0.2 * a * b), 0.015 * 295.5e-6);
  EXPECT_NEAR(bias.coverage_factor, 1.68, 0.03);

  // Sensitivity: gain u = 1.58 x 35e-6 / sqrt(3) = 31.93 uV/g, no offset term; the fit's Type A
  // (K1 = A1 - 3 A3) sqrt(20/36) x 25 uV = 19 uV/g. u_c = sqrt(31.93^2 + 19^2 + ...) = 37.5
  // uV/g; nu_eff = 29 x (37.5/19)^4 = 440; k between a rectangular's 1.65 and a normal's 1.96.
  const ParameterBudget& k1 = parameter(budget, "scale_factor_v_per_g");
  EXPECT_NEAR(term(k1, "meter gain").contribution, 1.58 * 35e-6 / std::sqrt(3.0), 0.05e-6);
  EXPECT_LT(term(k1, "meter offset").contribution, 1e-9);
  const double type_a = term(k1, "fit residuals").contribution;
  EXPECT_NEAR(type_a, fit.uncertainty.scale_factor_v_per_g, 1e-9);
  EXPECT_NEAR(type_a, std::sqrt(20.0 / 36.0) * term(k1, "fit residuals").standard_uncertainty,
              1e-9);
  double uc2 = 0;
  for (const BudgetContribution& c : k1.contributions)
    if (c.counted) uc2 += c.contribution * c.contribution;
  // The meter's linearity (issue 23): 0.0002 % of the largest reading (8.58 + 1.58 x 1.002 V)
  // + 0.0001 % of 10 V, each shape's amplitude rectangular of half that; the odd shape P3 over
  // the span is 3/8 cos + 5/8 cos 3 theta, so K1 = A1 - 3 A3 moves by -1.5 times its amplitude.
  const double linearity_u = 0.5 * (2e-6 * (8.58 + 1.58 * 1.002) + 1e-6 * 10) / std::sqrt(3.0);
  EXPECT_NEAR(term(k1, "meter linearity").contribution, 1.5 * linearity_u, 0.02 * linearity_u);
  const double uc = std::sqrt(std::pow(1.58 * 35e-6 / std::sqrt(3.0), 2) + type_a * type_a +
                              std::pow(1.5 * linearity_u, 2));
  EXPECT_NEAR(k1.combined_standard_uncertainty, uc, 0.03 * uc);
  EXPECT_NEAR(k1.combined_standard_uncertainty, std::sqrt(uc2), 1e-12);
  const double nu = 29 * std::pow(k1.combined_standard_uncertainty / type_a, 4);
  EXPECT_NEAR(k1.effective_dof, nu, 0.01 * nu);
  EXPECT_NEAR(k1.t_coverage_factor, coverage_factor(nu), 1e-9);
  EXPECT_GT(k1.coverage_factor, 1.65);
  EXPECT_LT(k1.coverage_factor, 1.96);
  EXPECT_NEAR(k1.expanded_uncertainty, k1.coverage_factor * k1.combined_standard_uncertainty,
              1e-15);
  EXPECT_GT(term(k1, "meter gain").contribution, type_a);

  // K0 = bias / K1: the gain error scales both and cancels (the correlation of the meter's
  // reading-proportional error); the offset remains: 28.87 uV / 1.58 V/g = 18.27 ug.
  const ParameterBudget& k0 = parameter(budget, "bias_g");
  EXPECT_LT(term(k0, "meter gain").contribution, 1e-9);
  EXPECT_NEAR(term(k0, "meter offset").contribution, 50e-6 / std::sqrt(3.0) / 1.58, 1e-8);

  // Levelling: second order, (1 - cos beta) K1 = 1.58 x beta^2 / 2, nonzero but small.
  EXPECT_GT(term(k1, "levelling").contribution, 0);
  EXPECT_LT(term(k1, "levelling").contribution, 1e-6);
  EXPECT_NEAR(term(k1, "levelling").sensitivity, 0, 1e-6);

  // SI: K1 / g_local and the gravity term K1 u(g) / g^2.
  const ParameterBudget& si = budget.scale_factor_v_per_m_s2;
  EXPECT_NEAR(si.value, fit.scale_factor_v_per_g / 9.8105, 1e-12);
  EXPECT_NEAR(term(si, "local gravity").contribution, 1.58 * 1e-5 / (9.8105 * 9.8105), 1e-9);

  // Monte Carlo of the same inputs agrees with the law of propagation.
  ASSERT_TRUE(k1.monte_carlo);
  EXPECT_EQ(k1.monte_carlo->trials, 10000u);
  EXPECT_NEAR(k1.monte_carlo->standard_uncertainty, k1.combined_standard_uncertainty,
              0.04 * k1.combined_standard_uncertainty);
  EXPECT_NEAR(bias.monte_carlo->standard_uncertainty, bias.combined_standard_uncertainty,
              0.04 * bias.combined_standard_uncertainty);
  EXPECT_TRUE(bias.monte_carlo->agrees_with_lpu);
  EXPECT_TRUE(k1.monte_carlo->agrees_with_lpu);
  EXPECT_FALSE(budget.monte_carlo_disagrees);
}

TEST(TumbleBudget, AdaptiveMonteCarloStopsAtTheTolerance) {
  const auto positions = group_positions(paper_bench_readings(8));
  const TumbleFit fit = fit_tumble(positions, Axis::x);
  MonteCarloOptions mc;
  mc.trials = 2000;
  mc.adaptive = true;
  mc.max_trials = 40000;
  const TumbleBudget b = tumble_budget(fit, positions, paper_bench_inputs(), mc);
  const auto& m = *parameter(b, "bias_v").monte_carlo;
  EXPECT_GE(m.trials, 4000u);
  EXPECT_LE(m.trials, 40000u);
  EXPECT_EQ(m.trials % 2000, 0u);
}

// Done when (issue 23): on the independent simulated bench (simulated_bench.hpp: meter errors
// from the 34401A's specification, a tilt of up to 0.5 deg, 1 % cross-axis sensitivity, angle
// jitter, g drawn) every model's every budgeted value is covered 95 % of the time, for the
// analytic U and the Monte Carlo interval. This bounded form runs few campaigns and accepts
// what that many allow: the binomial standard deviation sqrt(0.95 x 0.05 / n) times 3.3 (a
// family-wise 10 % over some 150 intervals), at least 2 %. The full form, 300 campaigns and more,
// is bench_budget_coverage (docs/calibration.md gives its figures).
TEST(TumbleBudget, CoverageOverSimulatedCampaignsIs95Percent) {
  testing::BenchSettings settings;
  settings.campaigns = kBoundedCampaigns;
  settings.monte_carlo_trials = kBoundedTrials;
  const auto coverage = testing::coverage_study(settings);
  const double band = std::max(0.02, 3.3 * std::sqrt(0.95 * 0.05 / settings.campaigns));
  std::set<std::string> models;
  // Per model, its values pooled: more intervals, a narrower band (3.3 binomial standard
  // deviations of the pooled count as if its values were independent). A term counted twice
  // shows here first (the matrix models at 0.99-1.00 when their residuals held the tilt).
  std::map<std::string, std::array<int, 3>> pooled;  // intervals, inside U, inside MC
  for (const auto& [key, c] : coverage) {
    auto& p = pooled[key.substr(0, key.find('/'))];
    p[0] += c.campaigns;
    p[1] += c.lpu_inside;
    p[2] += c.mc_inside;
  }
  for (const auto& [model, p] : pooled) {
    const double pooled_band = std::max(0.02, 3.3 * std::sqrt(0.95 * 0.05 / p[0]));
    EXPECT_NEAR(double(p[1]) / p[0], 0.95, pooled_band) << model << " pooled (law of propagation)";
    EXPECT_NEAR(double(p[2]) / p[0], 0.95, pooled_band) << model << " pooled (Monte Carlo)";
    std::printf("%-44s pooled U %.3f  MC %.3f  (+/- %.3f)\n", model.c_str(), double(p[1]) / p[0],
                double(p[2]) / p[0], pooled_band);
  }
  for (const auto& [key, c] : coverage) {
    models.insert(key.substr(0, key.find('/')));
    EXPECT_EQ(c.campaigns, settings.campaigns) << key;
    EXPECT_EQ(c.mc_campaigns, settings.campaigns) << key;
    const double lpu = double(c.lpu_inside) / c.campaigns;
    const double mc = double(c.mc_inside) / std::max(1, c.mc_campaigns);
    EXPECT_NEAR(lpu, 0.95, band) << key << " (law of propagation)";
    EXPECT_NEAR(mc, 0.95, band) << key << " (Monte Carlo)";
    std::printf("%-44s U %.3f  MC %.3f\n", key.c_str(), lpu, mc);
  }
  // Every model the report shows has a budget: three tumbles, three paper axes, the matrices,
  // the norm model.
  const std::set<std::string> expected{"matrix",   "matrix_extended", "norm",
                                       "paper X",  "paper Y",         "paper Z",
                                       "tumble X", "tumble Y",        "tumble Z"};
  EXPECT_EQ(models, expected);
}

TEST(TumbleBudget, CalibrateCarriesTheBudgetOfEveryAxisAndTemperatureWhenDeclared) {
  CalibrationOptions options;
  options.type_b = paper_bench_inputs();
  options.type_b.temperature_c = 27;
  options.type_b.temperature_u_c = 0.5;
  options.type_b.scale_tempco_per_k = 1e-4;  // ADXL335: +/- 0.01 %/deg C
  options.monte_carlo.trials = 0;
  const auto positions = group_positions(paper_bench_readings(9));
  const CalibrationResult r = calibrate(positions, Method::all, options);
  ASSERT_TRUE(r.axes[0] && r.axes[0]->budget);
  const ParameterBudget& k1 = parameter(*r.axes[0]->budget, "scale_factor_v_per_g");
  // 1.58 x sqrt(2^2 + 0.5^2) x 1e-4 / sqrt(3) = 1.881e-4 V/g: it dominates at 2 deg C off.
  EXPECT_NEAR(term(k1, "sensor temperature").contribution,
              1.58 * std::sqrt(4.25) * 1e-4 / std::sqrt(3.0), 1e-6);
}

}  // namespace
}  // namespace calbench::calibration
