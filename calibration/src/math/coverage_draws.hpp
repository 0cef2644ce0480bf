// Internal: the coverage factor for 95 % from the distribution of the sum of a budget's
// contributions (JCGM 101 5.11, GUM G.6.5), each drawn from its own distribution (Type A as a
// scaled t with its dof), 10^4 draws from a stream seeded alike for every budget. It equals the
// t quantile when every term is normal, and is smaller when a rectangular term dominates (1.65
// for a single one), where k = 2 would cover 99.8 %.
#pragma once

#include <vector>

#include "budget_model.hpp"
#include "calbench/calibration/uncertainty.hpp"

namespace calbench::calibration::detail {

// Since every budget starts the same stream, two budgets whose counted terms begin with the
// same kinds of distribution draw the same standardised values for those terms; only the
// contributions that scale them differ. CoverageDraws keeps the values of the last budget's
// terms and draws anew from where the next budget's kinds differ: the factor is the one a
// stream started for that budget alone gives, to the bit. One CoverageDraws serves the budgets
// of one model in turn (the parameters of a model share their rows); it holds 10^4 doubles a
// term (two for a t term) until it goes.
class CoverageDraws {
 public:
  // k such that |sum| <= k u_c with 95 % probability; 2 when no term is counted.
  double coverage_factor(const std::vector<BudgetContribution>& terms);

 private:
  enum class Shape { rectangular, triangular, normal, student_t };
  struct Kind {
    Shape shape = Shape::normal;
    double nu = 0;  // a t term's degrees of freedom, as drawn
    bool operator==(const Kind&) const = default;
  };
  struct Drawn {
    Kind kind;
    std::vector<double> value;  // the standardised draw: 2u - 1, u - u', or a normal
    std::vector<double> scale;  // a t term's sqrt(chi2(nu) / nu)
    Random after;               // the stream after this term's draws
  };
  static Kind kind_of(const BudgetContribution& term);
  static Drawn draw(Kind kind, Random& random);

  std::vector<Drawn> drawn_;
};

}  // namespace calbench::calibration::detail
