#include "coverage_draws.hpp"

#include <algorithm>
#include <cmath>
#include <cstddef>

namespace calbench::calibration::detail {

namespace {
constexpr int coverage_draw_count = 10000;
constexpr std::uint64_t coverage_seed = 95;

bool drawn_at_all(const BudgetContribution& term) { return term.counted && term.contribution > 0; }
}  // namespace

CoverageDraws::Kind CoverageDraws::kind_of(const BudgetContribution& term) {
  switch (term.distribution) {
    case Distribution::rectangular:
      return {Shape::rectangular, 0};
    case Distribution::triangular:
      return {Shape::triangular, 0};
    case Distribution::normal:
    case Distribution::student_t:
      if (std::isinf(term.dof) || term.dof > 1000) return {Shape::normal, 0};
      return {Shape::student_t, std::max(1.0, std::round(term.dof))};
  }
  return {Shape::normal, 0};
}

CoverageDraws::Drawn CoverageDraws::draw(Kind kind, Random& random) {
  // The values in the order, and from the calls, the sum of the contributions takes them.
  std::vector<double> value(coverage_draw_count), scale;
  switch (kind.shape) {
    case Shape::rectangular:
      for (double& v : value) v = 2 * random.uniform() - 1;
      break;
    case Shape::triangular:
      for (double& v : value) v = random.uniform() - random.uniform();
      break;
    case Shape::normal:
      for (double& v : value) v = random.normal();
      break;
    case Shape::student_t:
      scale.resize(coverage_draw_count);
      for (int i = 0; i < coverage_draw_count; ++i) {
        value[i] = random.normal();
        scale[i] = std::sqrt(random.chi_square(kind.nu) / kind.nu);
      }
      break;
  }
  return {kind, std::move(value), std::move(scale), random};
}

double CoverageDraws::coverage_factor(const std::vector<BudgetContribution>& terms) {
  double uc2 = 0;
  for (const BudgetContribution& t : terms)
    if (t.counted) uc2 += t.contribution * t.contribution;
  if (!(uc2 > 0)) return 2.0;

  // The terms the stream is drawn for, and how many of them the kept draws already hold.
  std::vector<const BudgetContribution*> drawn_terms;
  for (const BudgetContribution& t : terms)
    if (drawn_at_all(t)) drawn_terms.push_back(&t);
  std::size_t kept = 0;
  while (kept < drawn_.size() && kept < drawn_terms.size() &&
         drawn_[kept].kind == kind_of(*drawn_terms[kept]))
    ++kept;
  drawn_.erase(drawn_.begin() + std::ptrdiff_t(kept), drawn_.end());
  Random random = kept > 0 ? drawn_.back().after : Random(coverage_seed);
  for (std::size_t j = kept; j < drawn_terms.size(); ++j)
    drawn_.push_back(draw(kind_of(*drawn_terms[j]), random));

  std::vector<double> sums(coverage_draw_count, 0.0);
  for (std::size_t j = 0; j < drawn_terms.size(); ++j) {
    const double c = drawn_terms[j]->contribution;
    const Drawn& d = drawn_[j];
    switch (d.kind.shape) {
      case Shape::rectangular: {
        const double half_width = c * std::sqrt(3.0);
        for (int i = 0; i < coverage_draw_count; ++i) sums[i] += half_width * d.value[i];
        break;
      }
      case Shape::triangular: {
        const double half_width = c * std::sqrt(6.0);
        for (int i = 0; i < coverage_draw_count; ++i) sums[i] += half_width * d.value[i];
        break;
      }
      case Shape::normal:
        for (int i = 0; i < coverage_draw_count; ++i) sums[i] += c * d.value[i];
        break;
      case Shape::student_t:
        for (int i = 0; i < coverage_draw_count; ++i) sums[i] += c * d.value[i] / d.scale[i];
        break;
    }
  }
  for (double& s : sums) s = std::fabs(s);
  const std::size_t at = std::size_t(0.95 * coverage_draw_count);
  std::nth_element(sums.begin(), sums.begin() + std::ptrdiff_t(at), sums.end());
  return sums[at] / std::sqrt(uc2);
}

}  // namespace calbench::calibration::detail
