// Comparing the calibrations of one device over time: whether two calibrations agree within
// their expanded uncertainties (the E_n number) and the change per year of a calibrated value
// (a straight line through its history weighted by 1/u^2, its slope with its standard
// uncertainty). Pure functions, no I/O: the caller gives times as seconds since any epoch.
#pragma once

#include <optional>
#include <span>
#include <string>

namespace calbench::calibration {

// The length of a year in the drift's unit: the Julian year of 365.25 days.
inline constexpr double seconds_per_year = 365.25 * 86400.0;

// E_n = (x_latest - x_previous) / sqrt(U_latest^2 + U_previous^2), both U expanded at (about)
// 95 %. |E_n| <= 1: the two calibrations agree within their uncertainties.
struct Agreement {
  std::optional<double> en;    // absent when it cannot be formed (not_determined says why)
  bool agrees = false;         // |E_n| <= 1; false when en is absent
  std::string not_determined;  // "" when en is present
};

// Not determined (en absent): a value or U that is not finite, a negative U, or both U zero
// (there is no uncertainty to compare the difference with).
Agreement agreement(double latest, double latest_expanded_u, double previous,
                    double previous_expanded_u);

// One calibration of a value: when (seconds since any epoch, the same for every point), what,
// and its standard uncertainty u (k = 1).
struct DatedValue {
  double time_s = 0;
  double value = 0;
  double u = 0;
};

// The weighted straight line value = a + slope * t, weights 1/u_i^2, t in years. The slope's
// standard uncertainty is sqrt(1 / sum w_i (t_i - t_w)^2) (t_w the weighted mean time): it
// follows from the stated u alone, not scaled by the scatter; reduced_chi_square (with more
// than two points) tells whether the scatter is larger than those u say.
struct Drift {
  std::optional<double> per_year;            // the slope, in the value's unit per year
  std::optional<double> u_per_year;          // its standard uncertainty (k = 1)
  std::optional<double> reduced_chi_square;  // sum w_i r_i^2 / (n - 2), with n > 2 points
  std::size_t points = 0;                    // how many calibrations the line went through
  double span_years = 0;                     // from the first to the last calibration
  std::string not_determined;                // why per_year is absent, else ""
};

// Not determined (per_year absent): fewer than 2 points; a point whose u is zero, negative or
// not finite (its weight 1/u^2 does not exist: the line is not formed rather than have one
// point decide it alone), or whose time or value is not finite; every point at the same time
// (no span to measure a change over).
Drift drift_per_year(std::span<const DatedValue> history);

}  // namespace calbench::calibration
