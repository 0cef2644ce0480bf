// Measurement uncertainty after the GUM (JCGM 100:2008) and its Monte Carlo supplement (JCGM
// 101:2008): the Type B inputs of a bench as values with their source, the budget of every
// reported tumble parameter by the law of propagation and by Monte Carlo, and GUM 7.2.6
// rounding. Pure: no I/O.
#pragma once

#include <cstdint>
#include <optional>
#include <string>
#include <vector>

#include "calbench/calibration/statistics.hpp"
#include "calbench/calibration/tumble.hpp"

namespace calbench::calibration {

enum class Distribution { normal, rectangular, triangular, student_t };
std::string_view name_of(Distribution d);  // "normal" "rectangular" "triangular" "t"
std::optional<Distribution> distribution_from_name(std::string_view name);

// ---- Type B inputs ------------------------------------------------------------------------

// The validity interval of a DMM accuracy specification.
enum class SpecInterval { hours_24, days_90, year_1 };
std::string_view name_of(SpecInterval interval);
std::optional<SpecInterval> spec_interval_from_name(std::string_view name);  // "24h" "90d" "1y"

// A DC voltage accuracy: +/- (reading_fraction * |reading| + range_fraction * range), a bound
// (taken as rectangular).
struct DcAccuracy {
  double reading_fraction = 0;
  double range_fraction = 0;
};

// HP/Agilent 34401A DC voltage specifications (User's Guide, chapter 8 "Specifications", DC
// characteristics; the same figures are the test limits of its gain verification, chapter 4):
// accuracy after a 1-hour warm-up, 6.5 digits (NPLC >= 10), autozero on, Tcal +/- 5 deg C.
// Ranges 0.1, 1, 10, 100, 1000 V; throws CalibrationError for another range.
DcAccuracy hp34401a_dc_accuracy(double range_v, SpecInterval interval);
// Temperature coefficient per deg C outside 18..28 deg C (same form, per kelvin).
DcAccuracy hp34401a_dc_temperature_coefficient(double range_v);
// "Additional noise error" of the DC characteristics by integration time, a fraction of range:
// 0 for NPLC 100 and 10, 0.001 % for 1 and 0.2, 0.01 % for 0.02; plus 20 uV for DC volts below
// NPLC 10 (the footnote as the E1412A data sheet, which shares the converter, prints it: not
// verified against a 34401A copy). Throws for an NPLC the meter does not have.
double hp34401a_noise_adder_fraction_of_range(double nplc);
double hp34401a_noise_adder_v(double range_v, double nplc);
// Resolution by integration time (chapter 3, "Integration time"): 1e-4, 1e-5, 3e-6, 1e-6,
// 3e-7 x full scale for NPLC 0.02, 0.2, 1, 10, 100.
double hp34401a_resolution_v(double range_v, double nplc);
// DC voltage linearity of the User's Guide's specifications, "Measuring characteristics", DC
// voltage, "A/D Linearity: 0.0002 % of reading + 0.0001 % of range" (docs/calibration.md cites
// the copy it was checked against): the deviation from a straight line that
// the % of reading, taken as one gain error, does not hold. The same for every range.
DcAccuracy hp34401a_dc_linearity();
// "Additional error with autozero OFF" (the 34401A's footnote, as the E1412A data sheet, which
// shares the converter, prints it): 0.0002 % of range + 5 uV, stated only within 10 minutes of
// the last zero and at Tcal +/- 1 deg C.
double hp34401a_autozero_off_v(double range_v);

// Normal gravity on the ellipsoid (WGS 84 / GRS 80 closed form) at geodetic latitude, less the
// free-air gradient 3.086e-6 m/s^2 per metre of height.
double normal_gravity_m_s2(double latitude_deg, double height_m);
inline constexpr double standard_gravity_m_s2 = 9.80665;  // exact by definition (CGPM 1901)

// One quantity with its uncertainty as declared: a bound `half_width` of a distribution (the
// standard uncertainty is half_width / sqrt(3) for rectangular, / sqrt(6) for triangular) or,
// for normal, a standard uncertainty. `source` says where the figure comes from.
struct TypeBQuantity {
  double half_width = 0;
  Distribution distribution = Distribution::rectangular;
  std::string source;
  double standard_uncertainty() const;
};

// The meters' gain and offset errors as their calibration certificates state them, per range:
// an expanded uncertainty U = reading_fraction |reading| + range_fraction range with its coverage
// factor k, taken as normal (u = U / k). On a range it covers it replaces the data sheet's
// accuracy (the gain and offset rows); every other row of the meter stays the data sheet's.
struct MeterCertificate {
  struct OnRange {
    double range_v = 10;
    DcAccuracy expanded;
    double coverage_factor = 2;
  };
  std::vector<OnRange> ranges;
  std::string source;                       // which certificates, of which assets
  const OnRange* on(double range_v) const;  // nullptr: the range is not covered
};

// Everything a bench knows about its errors besides the data (docs/calibration.md "Uncertainty
// budget").
struct TypeBInputs {
  // The meter (one per channel, alike): accuracy of the interval since its calibration, on the
  // range the sequence used, and the integration time.
  double meter_range_v = 10;
  SpecInterval meter_interval = SpecInterval::year_1;
  double meter_nplc = 10;
  bool meter_autozero = true;
  std::optional<DcAccuracy> meter_accuracy;   // overrides the 34401A table (another meter)
  std::optional<DcAccuracy> meter_linearity;  // overrides hp34401a_dc_linearity (another meter)
  // Autorange: the range of each reading is the one the 34401A autoranges to (the smallest of
  // 0.1 .. 1000 V that holds it with 20 % overrange), and each range has its own gain and
  // offset errors (its own calibration constants); meter_range_v is then the largest.
  bool meter_autorange = false;
  std::string meter_source = "HP 34401A User's Guide, ch. 8 Specifications (DC characteristics)";
  // The meters' certificates (run.json `equipment`); nullopt: the data sheet's accuracy.
  std::optional<MeterCertificate> meter_certificate;

  // The sweep stage's angle: per position, independent between positions.
  double encoder_resolution_deg = 0.001;  // one count; rectangular +/- half a count
  double angle_tolerance_deg = 0;         // in-position window, when the fit uses the target
  double angle_repeatability_deg = 0;     // standard deviation (normal)
  std::string stage_source = "bench config: counts_per_deg, tolerance_deg";

  // Levelling: the rotation axis may be tilted from horizontal by up to this (rectangular), one
  // value for the whole campaign.
  double levelling_bound_deg = 0;
  std::string levelling_source = "not declared";
  // The sensor's cross-axis sensitivity (relative, a bound, rectangular): how a tilt's sin(beta)
  // of gravity along the rotation axis reaches the output. Used where the data do not give it
  // (a tumble without the three-axis matrix model); 0: not declared.
  double cross_axis_bound = 0;
  std::string cross_axis_source = "not declared";

  // Local gravity: the unit "g" of every result in V/g is this local value.
  double local_gravity_m_s2 = standard_gravity_m_s2;
  double local_gravity_u_m_s2 = 0;  // standard uncertainty
  std::string gravity_source = "standard gravity assumed (no local value declared)";

  // Temperature during the campaign, with the sensor's temperature coefficients: the results
  // hold at the reference temperature, the recorded deviation is a correction's uncertainty.
  std::optional<double> temperature_c;
  double temperature_u_c = 0;           // standard uncertainty of the campaign's temperature
  double reference_temperature_c = 25;  // of the sensor's specification
  double scale_tempco_per_k = 0;        // relative change of K1 per kelvin (bound)
  double bias_tempco_g_per_k = 0;       // change of the 0-g output per kelvin, in g (bound)
  std::string temperature_source = "not declared";

  // Type B bounds derived from the above, in volts (+/-, rectangular).
  DcAccuracy accuracy() const;
};

// The meter's gain and offset errors on one range as every budget counts them: the
// certificate's U / k (normal) where meter_certificate covers the range, else the accuracy
// (declared or the data sheet's, rectangular). A temperature outside 18..28 deg C adds the data
// sheet's coefficient (rectangular) to a certificate's u in quadrature.
struct MeterErrorTerms {
  double u_gain = 0;    // relative, standard
  double u_offset = 0;  // V, standard
  Distribution distribution = Distribution::rectangular;
  std::string source;  // what the gain row names: "34401A", "declared: ...", "certificate ..."
  bool from_certificate = false;
};
MeterErrorTerms meter_error_terms(const TypeBInputs& in, double range_v);

// ---- The budget ---------------------------------------------------------------------------

struct BudgetContribution {
  std::string source;  // "meter gain (34401A 1y, 0.0035 % of reading)", ...
  std::string kind;    // "A" or "B"
  Distribution distribution = Distribution::rectangular;
  double standard_uncertainty = 0;  // of the input, in `input_unit`
  std::string input_unit;
  double sensitivity = 0;   // d(parameter)/d(input); for a per-position input, the RSS over
                            // positions of the coefficients (so contribution = |c| u)
  double contribution = 0;  // |c| u (plus the second-order term where c vanishes), parameter unit
  double dof = infinite_dof;
  bool counted = true;  // false: shown for information, already inside another term
  std::string note;
  bool in_type_a = false;  // the effect is inside the counted Type A term (counted is false)
};

// Above this many effective degrees of freedom a budget says infinite (the t quantile is 1.960
// to four digits).
inline constexpr double dof_bound = 1e4;

struct MonteCarloSummary {
  std::size_t trials = 0;
  double mean = 0;
  double standard_uncertainty = 0;
  double low_95 = 0;  // probabilistically symmetric 95 % coverage interval
  double high_95 = 0;
  double tolerance = 0;  // numerical tolerance delta of JCGM 101 7.9 for u to 2 digits
  // JCGM 101 8.2: both ends of y +/- U within the tolerance (plus three times the sampling
  // error of the Monte Carlo interval ends) of the Monte Carlo interval.
  bool agrees_with_lpu = false;
};

struct ParameterBudget {
  std::string parameter;  // the JSON key: "scale_factor_v_per_g", "bias_v", ...
  std::string unit;
  double value = 0;
  std::vector<BudgetContribution> contributions;
  double combined_standard_uncertainty = 0;
  double effective_dof = infinite_dof;
  // k for 95 %: the t quantile for nu_eff when every counted term is normal; otherwise from the
  // distribution of the sum of the terms (a dominant rectangular term gives k < 1.96), which is
  // what makes 95 % of results fall within U. t_coverage_factor is the t quantile regardless.
  double coverage_factor = 2;
  double t_coverage_factor = 2;
  std::string coverage_basis;
  double expanded_uncertainty = 0;  // k u_c, 95 %
  std::optional<MonteCarloSummary> monte_carlo;
};

// How a Monte Carlo trial turns its draws into the parameters. The tumble fit is linear in the
// outputs: a trial's coefficients are the fixed estimator (the fit's projection) applied to the
// drawn outputs, so that the inputs independent between positions can be summed through it once.
//  - per_position: every input of every position drawn in each trial, the outputs recomputed
//    from the model and projected (each trial costs the sweep's size);
//  - through_estimator: the systematic inputs and the Type A variance drawn in each trial, the
//    per-position inputs as their sums through the projection (normal terms exactly, the
//    rectangular ones as normal with their exact covariance, the angles to second order);
//    each trial costs the number of coefficients, whatever the sweep's size;
//  - automatic: per_position for a sweep of at most 256 positions (cheap, and exact); above,
//    through_estimator where the shape it leaves out (the rectangular sums' fourth cumulant)
//    and the angles' neglected second-order scatter move no parameter's 95 % ends by a tenth
//    of its numerical tolerance, else per_position. docs/calibration.md.
// The paper constants' and the three-axis models' budgets take the same rule for their trials'
// meter errors: refitted every point at 256 points or fewer and under per_position, else summed
// through their effects where that is within a tenth of the tolerance (always under
// through_estimator).
enum class MonteCarloMethod { automatic, per_position, through_estimator };

struct MonteCarloOptions {
  std::size_t trials = 10000;  // JCGM 101: at least 10^4; with adaptive, the block size
  bool adaptive = false;       // JCGM 101 7.9: blocks until the tolerance is reached
  std::size_t max_trials = 200000;
  std::uint64_t seed = 20081;
  MonteCarloMethod method = MonteCarloMethod::automatic;
};

struct TumbleBudget {
  Axis axis = Axis::x;
  std::vector<ParameterBudget> parameters;  // scale_factor_v_per_g, bias_v, bias_g, and where
                                            // fitted k2_g_per_g2, misalignment_p_rad
  // The scale factor in SI: K1 / g_local, V/(m/s^2), with g_local's uncertainty added.
  ParameterBudget scale_factor_v_per_m_s2;
  double local_gravity_m_s2 = standard_gravity_m_s2;
  double local_gravity_u_m_s2 = 0;
  std::string gravity_source;
  bool monte_carlo_disagrees = false;  // some parameter's MC interval is off the LPU one
};

// The budget of one tumble fit: Type A from the fit's residuals (nu = N - p) and from the
// per-position scatter (shown; counted only where it exceeds the fit's), Type B from `inputs`;
// propagated by the law of propagation with sensitivity coefficients from refits of the model
// under each input's perturbation (first order, plus the second-order term GUM 5.1.2 asks for
// where the first vanishes, as for the levelling), and by Monte Carlo refits with every input
// drawn from its distribution (systematic inputs once per trial for the whole sweep).
TumbleBudget tumble_budget(const TumbleFit& fit, std::span<const Position> positions,
                           const TypeBInputs& inputs, const MonteCarloOptions& mc = {});

// The sensitivity of one channel to the direction of a tumble's rotation axis, relative to its
// scale factor, as the budget uses it for the first-order levelling term: estimated (the
// three-axis matrix's row, u its standard uncertainty, normal) or declared (a bound, value 0).
struct CrossAxisSensitivity {
  double value = 0;
  double u = 0;
  Distribution distribution = Distribution::normal;
  std::string source;
};
// The same budget with the cross-axis sensitivity the data give (calibrate() passes the
// matrix model's); without it, TypeBInputs::cross_axis_bound where declared.
TumbleBudget tumble_budget(const TumbleFit& fit, std::span<const Position> positions,
                           const TypeBInputs& inputs, const MonteCarloOptions& mc,
                           const std::optional<CrossAxisSensitivity>& cross_axis);

// ---- Rounding (GUM 7.2.6) -----------------------------------------------------------------

struct RoundedResult {
  std::string value;         // "8.58000"
  std::string uncertainty;   // "0.00034"
  int decimal_exponent = 0;  // the place both are rounded to: -5 for 0.00001
};

// u to `digits` significant digits (2), the value to the same decimal place. A zero or
// non-finite u leaves the value with 6 significant digits and u "0".
RoundedResult round_gum(double value, double u, int digits = 2);

}  // namespace calbench::calibration
