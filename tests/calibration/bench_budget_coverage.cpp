// The budgets' coverage study in full (issue 23, Done when): every model's every budgeted value
// over at least 300 simulated campaigns (simulated_bench.hpp), for the analytic U and the Monte
// Carlo interval. Prints one line per value and a summary; the figures go to
// docs/calibration.md with the conditions. Usage:
//   bench_budget_coverage [--campaigns N] [--trials M] [--seed S] [--tilt-deg B] [--cross-axis X]
//                         [--explain MODEL/QUANTITY] [--sources PREFIX]
// --explain prints that value's budget rows and its error in the first campaign, and stops.
// "rms z" is the root mean square over campaigns of (value - truth) / u_c: 1 for a budget whose
// u_c is the error's standard deviation, with a relative sampling spread of 1 / sqrt(2 N).
// --sources sets, over the campaigns and for every value whose key starts with PREFIX, the
// spread of the error each error source gives alone against the budget's rows for it.
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <random>
#include <string>

#include "simulated_bench.hpp"

namespace {

int explain_first_campaign(const calbench::calibration::testing::BenchSettings& settings,
                           const std::string& key) {
  using namespace calbench::calibration;
  const TypeBInputs in = testing::bench_inputs(settings);
  std::mt19937_64 engine(settings.seed);
  const testing::Campaign c = testing::draw_campaign(settings, in, engine);
  const auto noisy = testing::campaign_readings(c, settings, true, engine);
  const auto clean = testing::campaign_readings(c, settings, false, engine);
  CalibrationOptions options;
  options.type_b = in;
  options.monte_carlo.trials = settings.monte_carlo_trials;
  const CalibrationResult measured = calibrate(group_positions(noisy), Method::all, options);
  options.monte_carlo.trials = 0;
  const CalibrationResult truth = calibrate(group_positions(clean), Method::all, options);
  const auto m = testing::budgets_of(measured);
  const auto t = testing::budgets_of(truth);
  if (!m.contains(key) || !t.contains(key)) {
    std::fprintf(stderr, "bench_budget_coverage: no budgeted value %s\n", key.c_str());
    return 2;
  }
  const ParameterBudget& b = *m.at(key);
  std::printf("%s = %.9g %s, truth %.9g, error %.3g, u_c %.3g, k %.3f, U %.3g\n", key.c_str(),
              b.value, b.unit.c_str(), t.at(key)->value, b.value - t.at(key)->value,
              b.combined_standard_uncertainty, b.coverage_factor, b.expanded_uncertainty);
  // What each of the campaign's errors does alone (the others off, one reading per position
  // but for the noise): to set against the rows.
  const std::pair<const char*, testing::ErrorSources> alone[] = {
      {"meter", {true, false, false, false}},
      {"angles", {false, true, false, false}},
      {"tilt", {false, false, true, false}},
      {"noise", {false, false, false, true}}};
  for (const auto& [name, sources] : alone) {
    const auto readings = testing::campaign_readings(c, settings, sources, engine);
    const CalibrationResult one = calibrate(group_positions(readings), Method::all, options);
    const auto o = testing::budgets_of(one);
    if (o.contains(key))
      std::printf("  error from the %-6s alone: %.3g\n", name, o.at(key)->value - t.at(key)->value);
  }
  for (const BudgetContribution& r : b.contributions)
    std::printf("  %-90.90s u %.3g c %.3g -> %.3g%s\n", r.source.c_str(), r.standard_uncertainty,
                r.sensitivity, r.contribution,
                r.counted ? "" : (r.in_type_a ? " (in Type A)" : " (not counted)"));
  return 0;
}

// Per value and source, the spread of the error that source gives alone against the budget's
// rows for it (testing::source_spreads).
int sources_over_campaigns(const calbench::calibration::testing::BenchSettings& settings,
                           const std::string& prefix) {
  using namespace calbench::calibration;
  const auto sums = testing::source_spreads(settings, prefix, Method::all);
  std::printf(
      "campaigns %d, seed %llu: rms over campaigns of the error (each source alone) and "
      "of the budget's u (its rows for that source)\n",
      settings.campaigns, static_cast<unsigned long long>(settings.seed));
  std::printf("%-40s %-7s %11s %11s %7s\n", "model/quantity", "source", "rms error", "rms u",
              "ratio");
  for (const auto& [key, by_source] : sums)
    for (const auto& [name, s] : by_source) {
      const double e = std::sqrt(s.error2 / s.campaigns);
      const double u = std::sqrt(s.u2 / s.campaigns);
      std::printf("%-40s %-7s %11.3g %11.3g %7.3f\n", key.c_str(), name.c_str(), e, u,
                  u > 0 ? e / u : 0.0);
    }
  return 0;
}

}  // namespace

int main(int argc, char** argv) {
  using namespace calbench::calibration;
  testing::BenchSettings settings;
  std::string explain, sources;
  for (int i = 1; i + 1 < argc; i += 2) {
    const std::string flag = argv[i];
    const char* value = argv[i + 1];
    if (flag == "--campaigns")
      settings.campaigns = std::atoi(value);
    else if (flag == "--trials")
      settings.monte_carlo_trials = std::size_t(std::atol(value));
    else if (flag == "--tilt-deg")
      settings.tilt_bound_deg = std::atof(value);
    else if (flag == "--cross-axis")
      settings.cross_axis = std::atof(value);
    else if (flag == "--explain")
      explain = value;
    else if (flag == "--sources")
      sources = value;
    else if (flag == "--seed")
      settings.seed = std::uint64_t(std::atoll(value));
    else {
      std::fprintf(stderr, "bench_budget_coverage: unknown option %s\n", flag.c_str());
      return 2;
    }
  }
  if (settings.campaigns < 1) {
    std::fprintf(stderr, "bench_budget_coverage: --campaigns must be at least 1\n");
    return 2;
  }
  if (!explain.empty()) return explain_first_campaign(settings, explain);
  if (!sources.empty()) return sources_over_campaigns(settings, sources);
  const auto start = std::chrono::steady_clock::now();
  const auto coverage = testing::coverage_study(settings);
  const double seconds =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - start).count();
  std::printf(
      "campaigns %d, Monte Carlo trials %zu, seed %llu: tilt +/- %g deg, cross-axis %g, "
      "repeatability %g deg, encoder %g deg, g %g +/- %g m/s^2\n",
      settings.campaigns, settings.monte_carlo_trials,
      static_cast<unsigned long long>(settings.seed), settings.tilt_bound_deg, settings.cross_axis,
      settings.repeatability_deg, settings.encoder_deg, settings.local_gravity_m_s2,
      settings.local_gravity_u_m_s2);
  std::printf("%-46s %8s %8s %8s  %s\n", "model/quantity", "U", "MC", "rms z", "within 95 +/- 2 %");
  int outside = 0, values = 0;
  for (const auto& [key, c] : coverage) {
    const double lpu = double(c.lpu_inside) / c.campaigns;
    const double mc = c.mc_campaigns ? double(c.mc_inside) / c.mc_campaigns : 0.0;
    const bool lpu_ok = std::fabs(lpu - 0.95) <= 0.02;
    const bool mc_ok = c.mc_campaigns && std::fabs(mc - 0.95) <= 0.02;
    // Without trials there is no Monte Carlo interval to count.
    outside += (lpu_ok ? 0 : 1) + (c.mc_campaigns && !mc_ok ? 1 : 0);
    values += c.mc_campaigns ? 2 : 1;
    std::printf("%-46s %8.3f %8.3f %8.3f  %s%s\n", key.c_str(), lpu, mc,
                std::sqrt(c.z2_sum / c.campaigns), lpu_ok ? "U" : "-", mc_ok ? " MC" : " -");
  }
  std::printf(
      "%d of %d intervals outside 95 +/- 2 %% (binomial sd at 95 %%: %.3f); %.1f s, "
      "%.2f s per campaign\n",
      outside, values, std::sqrt(0.95 * 0.05 / settings.campaigns), seconds,
      seconds / settings.campaigns);
  return 0;
}
