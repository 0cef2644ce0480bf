// The budgets' speed-ups that must not move a digit: the coverage factor drawn through
// CoverageDraws (the draws a budget shares with the one before it kept) against a stream
// started for each budget alone, and the Monte Carlo summary's order statistics placed by
// selection against a full sort. Both references are the code as it was, kept here.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <limits>
#include <random>
#include <vector>

#include "../../calibration/src/math/budget_model.hpp"
#include "../../calibration/src/math/coverage_draws.hpp"

namespace calbench::calibration::detail {
namespace {

// The coverage factor as uncertainty.cpp computed it before CoverageDraws.
double fresh_stream_coverage_factor(const std::vector<BudgetContribution>& terms) {
  double uc2 = 0;
  for (const BudgetContribution& t : terms)
    if (t.counted) uc2 += t.contribution * t.contribution;
  if (!(uc2 > 0)) return 2.0;
  constexpr int draws = 10000;
  Random random(95);
  std::vector<double> sums(draws, 0.0);
  for (const BudgetContribution& t : terms) {
    if (!t.counted || !(t.contribution > 0)) continue;
    for (double& s : sums) {
      switch (t.distribution) {
        case Distribution::rectangular:
          s += random.symmetric(t.contribution * std::sqrt(3.0));
          break;
        case Distribution::triangular:
          s += t.contribution * std::sqrt(6.0) * (random.uniform() - random.uniform());
          break;
        case Distribution::normal:
        case Distribution::student_t:
          if (std::isinf(t.dof) || t.dof > 1000) {
            s += t.contribution * random.normal();
          } else {
            const double nu = std::max(1.0, std::round(t.dof));
            s += t.contribution * random.normal() / std::sqrt(random.chi_square(nu) / nu);
          }
          break;
      }
    }
  }
  for (double& s : sums) s = std::fabs(s);
  std::nth_element(sums.begin(), sums.begin() + std::ptrdiff_t(0.95 * draws), sums.end());
  return sums[std::size_t(0.95 * draws)] / std::sqrt(uc2);
}

BudgetContribution term(Distribution d, double contribution, double dof = infinite_dof,
                        bool counted = true) {
  BudgetContribution c;
  c.distribution = d;
  c.contribution = contribution;
  c.dof = dof;
  c.counted = counted;
  return c;
}

// The kinds a budget's terms come in, each way the stream is drawn for them: rectangular,
// triangular, normal, t by Wilson-Hilferty (nu >= 30), by Marsaglia-Tsang (nu < 30), with a
// shape below 1 (nu = 1), a dof above 1000 (normal), none drawn (not counted, zero).
std::vector<BudgetContribution> term_kinds(double scale) {
  return {term(Distribution::rectangular, 2.0 * scale),
          term(Distribution::triangular, 0.7 * scale),
          term(Distribution::normal, 1.3 * scale),
          term(Distribution::normal, 0.9 * scale, 432),
          term(Distribution::student_t, 1.1 * scale, 5),
          term(Distribution::student_t, 0.4 * scale, 0.6),
          term(Distribution::normal, 0.8 * scale, 5000),
          term(Distribution::rectangular, 3.0 * scale, infinite_dof, false),
          term(Distribution::rectangular, 0.0)};
}

TEST(CoverageDraws, EveryBudgetInTurnGetsTheFactorOfAStreamOfItsOwn) {
  std::mt19937 pick(7);
  CoverageDraws draws;
  std::vector<BudgetContribution> last;
  int shared_prefixes = 0;
  for (int budget = 0; budget < 120; ++budget) {
    const std::vector<BudgetContribution> kinds = term_kinds(1.0 + budget % 5);
    // Most budgets begin as the last one did (a model's parameters share their rows), then go
    // their own way; some are the last one again, some are its beginning alone.
    std::vector<BudgetContribution> terms;
    const int how = int(pick() % 4);
    if (how > 0 && !last.empty()) {
      const std::size_t keep = how == 3 ? last.size() : 1 + pick() % last.size();
      terms.assign(last.begin(), last.begin() + std::ptrdiff_t(keep));
      ++shared_prefixes;
    }
    const std::size_t more = how == 3 ? 0 : pick() % 6;
    for (std::size_t i = 0; i < more; ++i) terms.push_back(kinds[pick() % kinds.size()]);
    for (BudgetContribution& t : terms) t.contribution *= 1.0 + 0.01 * double(pick() % 10);
    EXPECT_EQ(draws.coverage_factor(terms), fresh_stream_coverage_factor(terms))
        << "budget " << budget << " of " << terms.size() << " terms";
    last = terms;
  }
  EXPECT_GT(shared_prefixes, 60);
}

TEST(CoverageDraws, EachKindAloneAndNoneAtAll) {
  for (const BudgetContribution& t : term_kinds(1.0)) {
    CoverageDraws draws;
    const std::vector<BudgetContribution> one{t};
    EXPECT_EQ(draws.coverage_factor(one), fresh_stream_coverage_factor(one));
  }
  CoverageDraws draws;
  EXPECT_EQ(draws.coverage_factor({}), 2.0);
  EXPECT_EQ(draws.coverage_factor({term(Distribution::normal, 1.0, infinite_dof, false)}), 2.0);
  // A single rectangular term: k of 95 % of a uniform distribution, sqrt(3) 0.95.
  EXPECT_NEAR(draws.coverage_factor({term(Distribution::rectangular, 1.0)}), std::sqrt(3.0) * 0.95,
              0.01);
}

// The summary as budget_monte_carlo.cpp computed it before its order statistics were selected:
// a full sort.
MonteCarloSummary sorted_summary(std::vector<double> v, const ParameterBudget& pb) {
  for (double& x : v) x = 2 * pb.value - x;
  MonteCarloSummary s;
  s.trials = v.size();
  for (double x : v) s.mean += x / double(v.size());
  double ss = 0;
  for (double x : v) ss += (x - s.mean) * (x - s.mean);
  s.standard_uncertainty = std::sqrt(ss / double(v.size() - 1));
  std::sort(v.begin(), v.end());
  const auto quantile = [&](double q) {
    const double pos = q * double(v.size() - 1);
    const std::size_t lo = std::size_t(std::floor(pos));
    const std::size_t hi = std::min(v.size() - 1, lo + 1);
    return v[lo] + (pos - double(lo)) * (v[hi] - v[lo]);
  };
  s.low_95 = quantile(0.025);
  s.high_95 = quantile(0.975);
  s.tolerance = numerical_tolerance(pb.combined_standard_uncertainty);
  const auto end_error = [&](double q) {
    const double m = double(v.size());
    const double k = std::max(10.0, std::sqrt(m));
    const double spacing = quantile(std::min(1.0, q + k / m)) - quantile(std::max(0.0, q - k / m));
    const double pdf = spacing > 0 ? (2 * k / m) / spacing : 0;
    return pdf > 0 ? std::sqrt(q * (1 - q) / m) / pdf : 0.0;
  };
  const double allowed_low = s.tolerance + 3 * end_error(0.025);
  const double allowed_high = s.tolerance + 3 * end_error(0.975);
  s.agrees_with_lpu = std::fabs(pb.value - pb.expanded_uncertainty - s.low_95) <= allowed_low &&
                      std::fabs(pb.value + pb.expanded_uncertainty - s.high_95) <= allowed_high;
  return s;
}

TEST(MonteCarloSummary, SelectedOrderStatisticsGiveTheSortsSummary) {
  std::mt19937_64 engine(11);
  std::normal_distribution<double> normal(1.66, 4e-5);
  for (const std::size_t n : {2u, 3u, 17u, 100u, 101u, 399u, 1000u, 10000u, 12345u, 40000u}) {
    for (const int shape : {0, 1, 2}) {
      std::vector<double> draws(n);
      for (double& x : draws) {
        x = normal(engine);
        if (shape == 1) x = std::round(x * 1e5) / 1e5;        // many ties
        if (shape == 2) x = std::exp(8 * (x - 1.66) / 4e-5);  // skewed, a long right tail
      }
      if (shape == 0 && n > 10) std::sort(draws.begin(), draws.end());  // sorted already
      ParameterBudget pb;
      pb.value = 1.66;
      pb.combined_standard_uncertainty = 4e-5;
      pb.expanded_uncertainty = 8e-5;
      const MonteCarloSummary want = sorted_summary(draws, pb);
      const MonteCarloSummary got = summarise(draws, pb);
      const std::string where = "n " + std::to_string(n) + ", shape " + std::to_string(shape);
      EXPECT_EQ(got.trials, want.trials) << where;
      EXPECT_EQ(got.mean, want.mean) << where;
      EXPECT_EQ(got.standard_uncertainty, want.standard_uncertainty) << where;
      EXPECT_EQ(got.low_95, want.low_95) << where;
      EXPECT_EQ(got.high_95, want.high_95) << where;
      EXPECT_EQ(got.tolerance, want.tolerance) << where;
      EXPECT_EQ(got.agrees_with_lpu, want.agrees_with_lpu) << where;
    }
  }
}

}  // namespace
}  // namespace calbench::calibration::detail
