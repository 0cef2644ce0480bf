// The source paper's method (Smelko et al.): additive constant = mean (eq. 3), multiplicative
// constant = half the peak-to-peak (eq. 6), calibrated value (eq. 7).
#pragma once

#include "calbench/calibration/types.hpp"

namespace calbench::calibration {

struct PaperConstants {
  double additive_v = 0;
  double multiplicative_v_per_g = 0;
};

// Uses the positions with `axis` under test that read that axis's own channel. The method is
// only meaningful for equally spaced positions over the full circle; anything else is an error.
PaperConstants fit_paper(std::span<const Position> positions, Axis axis);

// Eq. 7: a = (U - U_add) / c, in g.
double apply_paper(const PaperConstants& constants, double output_v);

}  // namespace calbench::calibration
