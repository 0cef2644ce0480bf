#include "calbench/calibration/uncertainty.hpp"

#include <algorithm>
#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <string>

#include "budget_model.hpp"
#include "calbench/base/enum_names.hpp"
#include "coverage_draws.hpp"

namespace calbench::calibration {

using detail::add_monte_carlo;
using detail::Budgeted;
using detail::budgeted;
using detail::CoverageDraws;
using detail::make_refit;
using detail::Perturbation;
using detail::rad_per_deg;
using detail::Random;
using detail::Refit;
using detail::TypeAScatter;
using detail::TypeBBounds;

namespace {
constexpr base::EnumName<Distribution> distribution_names[] = {
    {Distribution::normal, "normal"},
    {Distribution::rectangular, "rectangular"},
    {Distribution::triangular, "triangular"},
    {Distribution::student_t, "t"}};
constexpr base::EnumName<SpecInterval> spec_interval_names[] = {
    {SpecInterval::hours_24, "24h"}, {SpecInterval::days_90, "90d"}, {SpecInterval::year_1, "1y"}};
}  // namespace

std::string_view name_of(Distribution d) { return base::name_in(distribution_names, d); }
std::optional<Distribution> distribution_from_name(std::string_view name) {
  return base::value_in(distribution_names, name);
}

std::string_view name_of(SpecInterval interval) {
  return base::name_in(spec_interval_names, interval);
}
std::optional<SpecInterval> spec_interval_from_name(std::string_view name) {
  return base::value_in(spec_interval_names, name);
}

namespace {

// The 34401A's DC voltage table, % of reading and % of range, per range and interval.
struct RangeRow {
  double range_v;
  DcAccuracy by_interval[3];  // 24 h, 90 d, 1 y (percent)
  DcAccuracy tempco;          // per deg C (percent)
};
constexpr RangeRow hp34401a_dcv[] = {
    {0.1, {{0.0030, 0.0030}, {0.0040, 0.0035}, {0.0050, 0.0035}}, {0.0005, 0.0005}},
    {1.0, {{0.0020, 0.0006}, {0.0030, 0.0007}, {0.0040, 0.0007}}, {0.0005, 0.0001}},
    {10.0, {{0.0015, 0.0004}, {0.0020, 0.0005}, {0.0035, 0.0005}}, {0.0005, 0.0001}},
    {100.0, {{0.0020, 0.0006}, {0.0035, 0.0006}, {0.0045, 0.0006}}, {0.0005, 0.0001}},
    {1000.0, {{0.0020, 0.0006}, {0.0035, 0.0010}, {0.0045, 0.0010}}, {0.0005, 0.0001}},
};

const RangeRow& row_for(double range_v) {
  for (const RangeRow& r : hp34401a_dcv)
    if (std::fabs(range_v - r.range_v) < 1e-9 * r.range_v) return r;
  throw CalibrationError("34401A: no DC voltage range " + std::to_string(range_v) +
                         " V (0.1, 1, 10, 100, 1000 V)");
}

DcAccuracy from_percent(const DcAccuracy& a) {
  return {a.reading_fraction / 100.0, a.range_fraction / 100.0};
}

}  // namespace

DcAccuracy hp34401a_dc_accuracy(double range_v, SpecInterval interval) {
  return from_percent(row_for(range_v).by_interval[static_cast<int>(interval)]);
}

DcAccuracy hp34401a_dc_temperature_coefficient(double range_v) {
  return from_percent(row_for(range_v).tempco);
}

double hp34401a_noise_adder_fraction_of_range(double nplc) {
  const auto is = [&](double v) { return std::fabs(nplc - v) < 1e-9; };
  if (is(100) || is(10)) return 0;
  if (is(1) || is(0.2)) return 0.001 / 100;
  if (is(0.02)) return 0.01 / 100;
  throw CalibrationError("34401A: NPLC " + std::to_string(nplc) +
                         " is not one of 0.02, 0.2, 1, 10, 100");
}

double hp34401a_noise_adder_v(double range_v, double nplc) {
  const double fraction = hp34401a_noise_adder_fraction_of_range(nplc);
  return fraction == 0 ? 0.0 : fraction * range_v + 20e-6;
}

double hp34401a_resolution_v(double range_v, double nplc) {
  const auto is = [&](double v) { return std::fabs(nplc - v) < 1e-9; };
  double factor = 0;
  if (is(0.02)) factor = 1e-4;
  if (is(0.2)) factor = 1e-5;
  if (is(1)) factor = 3e-6;
  if (is(10)) factor = 1e-6;
  if (is(100)) factor = 3e-7;
  if (factor == 0)
    throw CalibrationError("34401A: NPLC " + std::to_string(nplc) +
                           " is not one of 0.02, 0.2, 1, 10, 100");
  return factor * range_v;
}

DcAccuracy hp34401a_dc_linearity() { return from_percent({0.0002, 0.0001}); }

double hp34401a_autozero_off_v(double range_v) {
  row_for(range_v);  // throws for a range the meter does not have
  return 0.0002 / 100 * range_v + 5e-6;
}

double normal_gravity_m_s2(double latitude_deg, double height_m) {
  const double phi = latitude_deg * std::numbers::pi / 180.0;
  const double s = std::sin(phi), s2 = std::sin(2 * phi);
  return 9.780327 * (1 + 0.0053024 * s * s - 0.0000058 * s2 * s2) - 3.086e-6 * height_m;
}

double TypeBQuantity::standard_uncertainty() const {
  switch (distribution) {
    case Distribution::rectangular:
      return half_width / std::sqrt(3.0);
    case Distribution::triangular:
      return half_width / std::sqrt(6.0);
    case Distribution::normal:
    case Distribution::student_t:
      return half_width;
  }
  return half_width;
}

DcAccuracy TypeBInputs::accuracy() const {
  DcAccuracy a =
      meter_accuracy ? *meter_accuracy : hp34401a_dc_accuracy(meter_range_v, meter_interval);
  // Outside Tcal +/- 5 deg C (18..28) the temperature coefficient adds per degree beyond.
  if (temperature_c && !meter_accuracy) {
    const double beyond = std::max(0.0, std::max(18.0 - *temperature_c, *temperature_c - 28.0));
    const DcAccuracy tc = hp34401a_dc_temperature_coefficient(meter_range_v);
    a.reading_fraction += beyond * tc.reading_fraction;
    a.range_fraction += beyond * tc.range_fraction;
  }
  return a;
}

const MeterCertificate::OnRange* MeterCertificate::on(double range_v) const {
  for (const OnRange& r : ranges)
    if (r.range_v == range_v) return &r;
  return nullptr;
}

MeterErrorTerms meter_error_terms(const TypeBInputs& in, double range_v) {
  TypeBInputs on_range = in;
  on_range.meter_range_v = range_v;
  MeterErrorTerms t;
  const MeterCertificate::OnRange* cert =
      in.meter_certificate ? in.meter_certificate->on(range_v) : nullptr;
  if (!cert || !(cert->coverage_factor > 0)) {
    const DcAccuracy a = on_range.accuracy();
    t.u_gain = a.reading_fraction / std::sqrt(3.0);
    t.u_offset = a.range_fraction * range_v / std::sqrt(3.0);
    t.source = in.meter_accuracy ? "declared: " + in.meter_source : "34401A";
    return t;
  }
  t.from_certificate = true;
  t.distribution = Distribution::normal;
  t.u_gain = cert->expanded.reading_fraction / cert->coverage_factor;
  t.u_offset = cert->expanded.range_fraction * range_v / cert->coverage_factor;
  if (in.temperature_c && !in.meter_accuracy) {
    const double beyond =
        std::max(0.0, std::max(18.0 - *in.temperature_c, *in.temperature_c - 28.0));
    const DcAccuracy tc = hp34401a_dc_temperature_coefficient(range_v);
    t.u_gain = std::hypot(t.u_gain, beyond * tc.reading_fraction / std::sqrt(3.0));
    t.u_offset = std::hypot(t.u_offset, beyond * tc.range_fraction * range_v / std::sqrt(3.0));
  }
  char text[160];
  std::snprintf(text, sizeof text, ": U = %.4g %% of reading + %.4g %% of range, k = %g",
                cert->expanded.reading_fraction * 100, cert->expanded.range_fraction * 100,
                cert->coverage_factor);
  t.source = in.meter_certificate->source + text;
  return t;
}

// ---- Rounding ------------------------------------------------------------------------------

namespace {

// What snprintf of "%.*f" (fixed) or "%.*g" (general) into round_gum's 64-byte buffer wrote:
// std::to_chars with a precision writes printf's text in the "C" locale, without printf's cost.
std::string printed(double x, std::chars_format format, int precision) {
  constexpr std::size_t kept = 63;  // what the buffer held besides its terminating zero
  std::array<char, 1100> text;      // the longest "%.*f" a rounded double needs, and more
  const std::to_chars_result written =
      std::to_chars(text.data(), text.data() + text.size(), x, format, precision);
  if (written.ec != std::errc()) {
    char buffer[kept + 1];
    std::snprintf(buffer, sizeof buffer, format == std::chars_format::fixed ? "%.*f" : "%.*g",
                  precision, x);
    return buffer;
  }
  return std::string(text.data(), std::min(std::size_t(written.ptr - text.data()), kept));
}

// 10^n as std::pow(10.0, n) gives it, from a table it filled once (the rounding needs a few
// for each of thousands of values in a history).
double power_of_ten(int n) {
  constexpr int lowest = -400, highest = 400;
  static const std::array<double, highest - lowest + 1> powers = [] {
    std::array<double, highest - lowest + 1> filled{};
    for (int p = lowest; p <= highest; ++p) filled[std::size_t(p - lowest)] = std::pow(10.0, p);
    return filled;
  }();
  if (n < lowest || n > highest) return std::pow(10.0, n);
  return powers[std::size_t(n - lowest)];
}

}  // namespace

RoundedResult round_gum(double value, double u, int digits) {
  RoundedResult r;
  if (!(u > 0) || !std::isfinite(u)) {
    r.value = printed(value, std::chars_format::general, 6);
    r.uncertainty = "0";
    return r;
  }
  int exponent = int(std::floor(std::log10(u))) - (digits - 1);
  // Rounding may carry u to one more digit (0.000995 -> 0.0010): use the rounded value's place.
  const double scaled = std::round(u / power_of_ten(exponent));
  if (scaled >= power_of_ten(digits)) ++exponent;
  r.decimal_exponent = exponent;
  const double quantum = power_of_ten(exponent);
  const double u_rounded = std::round(u / quantum) * quantum;
  const double v_rounded = std::round(value / quantum) * quantum;
  const int decimals = std::max(0, -exponent);
  r.value = printed(v_rounded == 0 ? 0.0 : v_rounded, std::chars_format::fixed, decimals);
  r.uncertainty = printed(u_rounded, std::chars_format::fixed, decimals);
  return r;
}

// ---- The tumble budget -------------------------------------------------------------------

namespace {

// Combined u, nu_eff and the t distribution's k; a contribution below 1e-9 of u_c (zero by
// construction, left by rounding) is exactly 0, its sensitivity too.
void combine_standard_terms(ParameterBudget& pb) {
  std::vector<double> us, dofs;
  double uc2 = 0;
  double total2 = 0;
  for (const BudgetContribution& bc : pb.contributions)
    if (bc.counted) total2 += bc.contribution * bc.contribution;
  // Zero by construction (the meter's offset on a scale factor): what rounding leaves is 0.
  for (BudgetContribution& bc : pb.contributions)
    if (std::fabs(bc.contribution) <= 1e-9 * std::sqrt(total2)) {
      bc.contribution = 0;
      bc.sensitivity = 0;
    }
  for (const BudgetContribution& bc : pb.contributions) {
    if (!bc.counted) continue;
    us.push_back(bc.contribution);
    dofs.push_back(bc.dof);
    uc2 += bc.contribution * bc.contribution;
  }
  pb.combined_standard_uncertainty = std::sqrt(uc2);
  pb.effective_dof = welch_satterthwaite(us.data(), dofs.data(), int(us.size()));
  if (pb.effective_dof > dof_bound) pb.effective_dof = infinite_dof;
  pb.t_coverage_factor = coverage_factor(pb.effective_dof);
}

// k (from the combined distribution where a counted term is not normal) and U.
void combine_coverage_terms(ParameterBudget& pb, CoverageDraws& draws) {
  bool all_normal = true;
  for (const BudgetContribution& bc : pb.contributions)
    if (bc.counted && bc.contribution > 0 && bc.distribution != Distribution::normal &&
        bc.distribution != Distribution::student_t)
      all_normal = false;
  pb.coverage_factor = all_normal ? pb.t_coverage_factor : draws.coverage_factor(pb.contributions);
  pb.coverage_basis = all_normal ? "t distribution with the Welch-Satterthwaite dof"
                                 : "distribution of the sum of the contributions";
  pb.expanded_uncertainty = pb.coverage_factor * pb.combined_standard_uncertainty;
}

// Fills combined u, nu_eff, k (from the combined distribution) and U.
void combine_terms(ParameterBudget& pb, CoverageDraws& draws) {
  combine_standard_terms(pb);
  combine_coverage_terms(pb, draws);
}

}  // namespace

void detail::combine_standard(ParameterBudget& pb) { combine_standard_terms(pb); }

void detail::combine_coverage(ParameterBudget& pb, CoverageDraws& draws) {
  combine_coverage_terms(pb, draws);
}

void detail::combine(ParameterBudget& pb) {
  CoverageDraws draws;
  combine_terms(pb, draws);
}

namespace {

// A contribution's source text: `pattern` filled with `values` (a declared source is up to 500
// characters).
template <typename... Values>
std::string describe(const char* pattern, Values... values) {
  char text[768];
  std::snprintf(text, sizeof text, pattern, values...);
  return std::string(text);
}

TypeAScatter type_a_scatter(const TumbleFit& fit, const Refit& refit) {
  TypeAScatter a;
  a.dof_fit = double(fit.degrees_of_freedom);
  double rss = 0;
  for (double e : fit.residual_v) rss += e * e;
  a.s_fit = a.dof_fit > 0 ? std::sqrt(rss / a.dof_fit) : 0.0;
  double pooled_ss = 0;
  for (const Position* p : refit.design.used) {
    const ChannelStats& c = p->channel[index_of(fit.axis)];
    if (c.count >= 2 && std::isfinite(c.std_dev)) {
      pooled_ss += double(c.count - 1) * c.std_dev * c.std_dev;
      a.pooled_dof += double(c.count - 1);
    }
  }
  a.s_pooled = a.pooled_dof > 0 ? std::sqrt(pooled_ss / a.pooled_dof) : 0.0;
  return a;
}

TypeBBounds type_b_bounds(const TypeBInputs& in) {
  TypeBBounds b;
  b.accuracy = in.accuracy();
  b.meter = meter_error_terms(in, in.meter_range_v);
  b.u_gain = b.meter.u_gain;
  b.u_offset = b.meter.u_offset;
  b.adder_v = in.meter_accuracy ? 0.0 : hp34401a_noise_adder_v(in.meter_range_v, in.meter_nplc);
  b.resolution_v = in.meter_accuracy ? 0.0 : hp34401a_resolution_v(in.meter_range_v, in.meter_nplc);
  b.u_resolution = 0.5 * b.resolution_v / std::sqrt(3.0);
  b.tilt_bound_rad = in.levelling_bound_deg * rad_per_deg;
  b.u_encoder = 0.5 * in.encoder_resolution_deg * rad_per_deg / std::sqrt(3.0);
  b.u_tolerance = in.angle_tolerance_deg * rad_per_deg / std::sqrt(3.0);
  b.u_repeat = in.angle_repeatability_deg * rad_per_deg;
  b.delta_t = in.temperature_c ? *in.temperature_c - in.reference_temperature_c : 0.0;
  b.delta_t_eff = std::sqrt(b.delta_t * b.delta_t + in.temperature_u_c * in.temperature_u_c);
  b.autozero_off_v =
      in.meter_autozero || in.meter_accuracy ? 0.0 : hp34401a_autozero_off_v(in.meter_range_v);
  return b;
}

// How each budgeted parameter of the refit answers its inputs: to a systematic input of the
// whole sweep, and to the output and the angle of each position.
class Sensitivities {
 public:
  explicit Sensitivities(const Refit& refit)
      : refit_(refit),
        p0_(refit.parameters(refit.outputs({}))),
        d_param_d_y_(refit.jacobian * refit.projection),
        d_y_d_angle_(refit.frame.size()) {
    for (std::size_t r = 0; r < refit.frame.size(); ++r) {
      const double h = 1e-6;
      const Eigen::Vector3d& v = refit.frame[r];
      const auto turned = [&](double a) {
        return refit.model(Eigen::Vector3d(std::cos(a) * v(0) - std::sin(a) * v(1),
                                           std::sin(a) * v(0) + std::cos(a) * v(1), v(2)));
      };
      d_y_d_angle_[r] = (turned(h) - turned(-h)) / (2 * h);
    }
  }

  // The parameters at the nominal outputs.
  const Eigen::VectorXd& nominal() const { return p0_; }

  // A systematic input of standard uncertainty u acting through `apply`: central differences at
  // +/- u give the sensitivity c and the curvature (GUM 5.1.2: the second-order term).
  template <typename Apply>
  double systematic(Apply&& apply, double u, int k, double& c) const {
    if (!(u > 0)) {
      c = 0;
      return 0.0;
    }
    Perturbation up, down;
    apply(up, u);
    apply(down, -u);
    const double pu = refit_.parameters(refit_.outputs(up))(k);
    const double pd = refit_.parameters(refit_.outputs(down))(k);
    c = (pu - pd) / (2 * u);
    const double c2 = (pu - 2 * p0_(k) + pd) / (u * u);
    return std::sqrt(c * c * u * u + 0.5 * c2 * c2 * u * u * u * u);
  }

  // An input on each position's output, independent between positions, standard uncertainty
  // u_at(r) at r; c_rss is the RSS of the coefficients.
  template <typename UAt>
  double per_output(UAt&& u_at, int k, double& c_rss) const {
    return per_position([&](std::size_t r) { return d_param_d_y_(k, Eigen::Index(r)); }, u_at,
                        c_rss);
  }
  // The same for an input on each position's angle.
  template <typename UAt>
  double per_angle(UAt&& u_at, int k, double& c_rss) const {
    return per_position(
        [&](std::size_t r) { return d_param_d_y_(k, Eigen::Index(r)) * d_y_d_angle_[r]; }, u_at,
        c_rss);
  }

 private:
  template <typename Coefficient, typename UAt>
  double per_position(Coefficient&& coefficient, UAt&& u_at, double& c_rss) const {
    double sum = 0, c2 = 0;
    for (std::size_t r = 0; r < refit_.frame.size(); ++r) {
      const double c = coefficient(r);
      sum += c * c * u_at(r) * u_at(r);
      c2 += c * c;
    }
    c_rss = std::sqrt(c2);
    return std::sqrt(sum);
  }

  const Refit& refit_;
  Eigen::VectorXd p0_;
  Eigen::MatrixXd d_param_d_y_;  // parameters x positions
  std::vector<double> d_y_d_angle_;
};

// Type A: the fit's and the scatter's; the larger is counted (both see the noise of the
// position means, the fit's also any lack of fit and the angle scatter). Returns whether the
// fit's residuals are the counted term: then every effect independent between positions (the
// stage's angle, the meter's resolution and noise) is inside it.
bool add_type_a(ParameterBudget& pb, const Sensitivities& s, const Refit& refit,
                const TypeAScatter& a, int k) {
  double c_rss = 0;
  const double u_a_fit = s.per_output([&](std::size_t) { return a.s_fit; }, k, c_rss);
  BudgetContribution a_fit{"fit residuals (Type A, nu = N - p)",
                           "A",
                           Distribution::normal,
                           a.s_fit,
                           "V",
                           c_rss,
                           u_a_fit,
                           a.dof_fit > 0 ? a.dof_fit : infinite_dof,
                           true,
                           "the scatter of the position means about the fit: holds the readings' "
                           "noise, the meter's resolution and the stage's angle scatter"};
  const double u_a_scatter = s.per_output(
      [&](std::size_t r) { return a.s_pooled / std::sqrt(std::max(1.0, refit.readings[r])); }, k,
      c_rss);
  BudgetContribution a_scatter{"scatter within positions (Type A, pooled)",
                               "A",
                               Distribution::normal,
                               a.s_pooled,
                               "V per reading",
                               c_rss,
                               u_a_scatter,
                               a.pooled_dof > 0 ? a.pooled_dof : infinite_dof,
                               true,
                               "the readings' noise at each position; not the angle's scatter"};
  const bool fit_larger = u_a_fit >= u_a_scatter || a.pooled_dof == 0;
  (fit_larger ? a_scatter : a_fit).counted = false;
  (fit_larger ? a_scatter : a_fit).note = "the larger Type A term is counted, not both";
  pb.contributions.push_back(a_fit);
  if (a.pooled_dof > 0) pb.contributions.push_back(a_scatter);
  return fit_larger;
}

// A row for an effect inside the counted Type A term: shown with its u and c, not added.
void mark_in_type_a(BudgetContribution& row) {
  row.in_type_a = true;
  row.counted = false;
  row.note = "in Type A: " + row.note;
}

// The meter: gain and offset (one error for the campaign), noise adder and resolution (per
// position), linearity (one shape for the campaign), autozero off (one offset for the campaign).
void add_meter(ParameterBudget& pb, const Sensitivities& s, const Refit& refit,
               const TypeBInputs& in, const TypeBBounds& b, bool fit_type_a, int k) {
  double c = 0;
  const std::string interval(name_of(in.meter_interval));
  const double gain_contribution =
      s.systematic([&](Perturbation& p, double v) { p.gain = v; }, b.u_gain, k, c);
  pb.contributions.push_back(
      {b.meter.from_certificate
           ? describe("meter gain (%s, %g V range)", b.meter.source.c_str(), in.meter_range_v)
           : describe("meter gain: %.4g %% of reading (%s, %g V range, %s)",
                      b.accuracy.reading_fraction * 100, b.meter.source.c_str(), in.meter_range_v,
                      interval.c_str()),
       "B", b.meter.distribution, b.u_gain, "1 (relative)", c, gain_contribution, infinite_dof,
       true, "one error for the whole campaign: scales bias and sensitivity together"});
  const double offset_contribution =
      s.systematic([&](Perturbation& p, double v) { p.offset_v = v; }, b.u_offset, k, c);
  pb.contributions.push_back(
      {b.meter.from_certificate
           ? describe("meter offset (%s, %g V range)", b.meter.source.c_str(), in.meter_range_v)
           : describe("meter offset: %.4g %% of range (%g V range, %s)",
                      b.accuracy.range_fraction * 100, in.meter_range_v, interval.c_str()),
       "B", b.meter.distribution, b.u_offset, "V", c, offset_contribution, infinite_dof, true,
       "one error for the whole campaign"});
  if (b.linearity_v > 0) {
    // Two shapes over the span, each a rectangular amplitude of half the bound.
    const double u_shape = 0.5 * b.linearity_v / std::sqrt(3.0);
    double c_even = 0, c_odd = 0;
    const double even = s.systematic([&](Perturbation& p, double v) { p.linearity_even_v = v; },
                                     u_shape, k, c_even);
    const double odd =
        s.systematic([&](Perturbation& p, double v) { p.linearity_odd_v = v; }, u_shape, k, c_odd);
    pb.contributions.push_back(
        {describe("meter linearity: %.4g %% of reading + %.4g %% of range (%s)",
                  b.linearity.reading_fraction * 100, b.linearity.range_fraction * 100,
                  in.meter_linearity ? "declared" : "34401A data sheet"),
         "B", Distribution::rectangular, u_shape, "V", std::hypot(c_even, c_odd),
         std::hypot(even, odd), infinite_dof, true,
         "one deviation from a straight line for the campaign, as two shapes over the readings' "
         "span (Legendre P2 and P3), each a rectangular amplitude of half the bound"});
  }
  if (b.autozero_off_v > 0) {
    const double u_az = b.autozero_off_v / std::sqrt(3.0);
    const double contribution =
        s.systematic([&](Perturbation& p, double v) { p.offset_v = v; }, u_az, k, c);
    pb.contributions.push_back(
        {describe("meter autozero off: 0.0002 %% of range + 5 uV (%g V range)", in.meter_range_v),
         "B", Distribution::rectangular, u_az, "V", c, contribution, infinite_dof, true,
         "the specification holds within 10 minutes of the last zero and at Tcal +/- 1 deg C; "
         "beyond, the autozero-off error cannot be stated from the specifications"});
  }
  double c_rss = 0;
  if (b.adder_v > 0) {
    const double contribution = s.per_output(
        [&](std::size_t r) {
          return b.adder_v / std::sqrt(3.0) / std::sqrt(std::max(1.0, refit.readings[r]));
        },
        k, c_rss);
    BudgetContribution row{
        describe("meter noise adder at NPLC %g (%.3g V)", in.meter_nplc, b.adder_v),
        "B",
        Distribution::rectangular,
        b.adder_v / std::sqrt(3.0),
        "V per reading",
        c_rss,
        contribution,
        infinite_dof,
        true,
        "a specification bound of the reading noise; per position, averaged "
        "over its readings"};
    // The readings' noise is what both Type A terms measure.
    mark_in_type_a(row);
    pb.contributions.push_back(row);
  }
  if (b.u_resolution > 0) {
    const double contribution = s.per_output([&](std::size_t) { return b.u_resolution; }, k, c_rss);
    BudgetContribution row{
        describe("meter resolution %.3g V at NPLC %g", b.resolution_v, in.meter_nplc),
        "B",
        Distribution::rectangular,
        b.u_resolution,
        "V",
        c_rss,
        contribution,
        infinite_dof,
        true,
        "half a digit, per position"};
    if (fit_type_a) mark_in_type_a(row);
    pb.contributions.push_back(row);
  }
}

// The stage: the angle of each position (encoder, tolerance, repeatability: inside the fit's
// residuals when those are counted) and the levelling of its rotation axis (one error for the
// sweep), to first order through the channel's cross-axis sensitivity to the rotation axis.
void add_stage(ParameterBudget& pb, const Sensitivities& s, const TypeBInputs& in,
               const TypeBBounds& b, bool fit_type_a, int k) {
  const auto angle_term = [&](const std::string& name, Distribution d, double u,
                              const std::string& note) {
    if (!(u > 0)) return;
    double c_rss = 0;
    const double contribution = s.per_angle([&](std::size_t) { return u; }, k, c_rss);
    BudgetContribution row{name, "B", d, u, "rad", c_rss, contribution, infinite_dof, true, note};
    if (fit_type_a) mark_in_type_a(row);
    pb.contributions.push_back(row);
  };
  angle_term(describe("stage encoder resolution %g deg (half a count)", in.encoder_resolution_deg),
             Distribution::rectangular, b.u_encoder, "per position, independent between positions");
  angle_term(describe("stage in-position tolerance %g deg", in.angle_tolerance_deg),
             Distribution::rectangular, b.u_tolerance, "per position");
  angle_term(describe("stage repeatability %g deg (%s)", in.angle_repeatability_deg,
                      in.stage_source.c_str()),
             Distribution::normal, b.u_repeat, "per position");
  if (!(b.tilt_bound_rad > 0)) return;
  const double u_tilt = b.tilt_bound_rad / std::sqrt(3.0);
  double c = 0;
  const double contribution =
      s.systematic([&](Perturbation& p, double v) { p.tilt_rad = v; }, u_tilt, k, c);
  const std::string first_order =
      b.cross_axis_known
          ? describe(
                "first order through the cross-axis sensitivity %.3g (u %.2g, %s), second "
                "order through cos(beta)",
                b.cross_axis.value, b.cross_axis.u, b.cross_axis.source.c_str())
          : std::string(
                "second order through cos(beta) only: the cross-axis sensitivity is "
                "neither estimated nor declared, so the first-order term sin(beta) x "
                "cross-axis cannot be stated");
  pb.contributions.push_back({describe("levelling of the rotation axis, +/- %g deg (%s)",
                                       in.levelling_bound_deg, in.levelling_source.c_str()),
                              "B", Distribution::rectangular, u_tilt, "rad", c, contribution,
                              infinite_dof, true, first_order});
  if (!(b.cross_axis.u > 0)) return;
  // The tilt times the cross-axis sensitivity's own uncertainty (GUM 5.1.2, a product of
  // independent inputs): sin(beta) K1 delta reaches the parameter as a constant output does.
  double c_constant = 0;
  s.systematic([&](Perturbation& p, double v) { p.offset_v = v; }, 1e-6, k, c_constant);
  const double k1 = std::fabs(s.nominal()(0));
  const double product_u = k1 * b.cross_axis.u * u_tilt;
  pb.contributions.push_back(
      {describe("levelling x cross-axis sensitivity's uncertainty (%s)",
                b.cross_axis.source.c_str()),
       "B",
       b.cross_axis.distribution == Distribution::rectangular ? Distribution::rectangular
                                                              : Distribution::normal,
       product_u, "V", c_constant, std::fabs(c_constant) * product_u, infinite_dof, true,
       "the product K1 u(cross-axis) u(beta): the tilt's first-order term as far as the "
       "cross-axis sensitivity is uncertain"});
}

// The sensor's temperature coefficient, for the scale factor and the biases, when the
// temperature is known.
void add_temperature(ParameterBudget& pb, const TypeBInputs& in, const TypeBBounds& b, double k1,
                     int k) {
  if (!in.temperature_c || !(k == 0 || k == 1 || k == 2)) return;
  const bool scale = k == 0;
  const double bound = scale ? in.scale_tempco_per_k : in.bias_tempco_g_per_k;
  if (!(bound > 0)) return;
  const double u_tc = bound / std::sqrt(3.0);
  // K1(T) = K1 (1 + alpha dT); the 0-g output moves by K1 beta dT (V), beta dT (g).
  const double sensitivity = (k == 1 ? 1.0 : k1) * b.delta_t_eff;
  pb.contributions.push_back(
      {describe("sensor temperature coefficient, %.1f deg C against %.1f deg C (%s)",
                *in.temperature_c, in.reference_temperature_c, in.temperature_source.c_str()),
       "B", Distribution::rectangular, u_tc, scale ? "1/K" : "g/K", sensitivity,
       std::fabs(sensitivity) * u_tc, infinite_dof, true,
       "sensitivity: the parameter times the temperature's deviation (with its u)"});
}

// The scale factor in SI units: K1 / g_local, with g_local's uncertainty.
ParameterBudget scale_factor_si(const ParameterBudget& k1b, const TypeBInputs& in,
                                CoverageDraws& draws) {
  ParameterBudget si;
  si.parameter = "scale_factor_v_per_m_s2";
  si.unit = "V/(m/s^2)";
  const double g = in.local_gravity_m_s2;
  si.value = k1b.value / g;
  for (BudgetContribution bc : k1b.contributions) {
    bc.sensitivity /= g;
    bc.contribution /= g;
    si.contributions.push_back(bc);
  }
  si.contributions.push_back(
      {"local gravity " + describe("%.7g m/s^2", g) + " (" + in.gravity_source + ")", "B",
       Distribution::normal, in.local_gravity_u_m_s2, "m/s^2", -k1b.value / (g * g),
       k1b.value / (g * g) * in.local_gravity_u_m_s2, infinite_dof, true,
       "the unit g of V/g is this local value"});
  combine_terms(si, draws);
  return si;
}

// The law of propagation of uncertainty: every budgeted parameter's terms, combined.
TumbleBudget propagated_budget(const Refit& refit, const TypeAScatter& a, const TypeBInputs& in,
                               const TypeBBounds& b) {
  const Sensitivities s(refit);
  const Eigen::VectorXd& p0 = s.nominal();
  TumbleBudget out;
  out.local_gravity_m_s2 = in.local_gravity_m_s2;
  out.local_gravity_u_m_s2 = in.local_gravity_u_m_s2;
  out.gravity_source = in.gravity_source;
  CoverageDraws draws;
  for (const Budgeted& budgeted_parameter : budgeted) {
    const int k = budgeted_parameter.index;
    if (std::isnan(p0(k))) continue;
    ParameterBudget pb;
    pb.parameter = budgeted_parameter.key;
    pb.unit = budgeted_parameter.unit;
    pb.value = p0(k);
    const bool fit_type_a = add_type_a(pb, s, refit, a, k);
    add_meter(pb, s, refit, in, b, fit_type_a, k);
    add_stage(pb, s, in, b, fit_type_a, k);
    add_temperature(pb, in, b, p0(0), k);
    combine_terms(pb, draws);
    out.parameters.push_back(std::move(pb));
  }
  out.scale_factor_v_per_m_s2 = scale_factor_si(out.parameters.front(), in, draws);
  return out;
}

}  // namespace

TumbleBudget tumble_budget(const TumbleFit& fit, std::span<const Position> positions,
                           const TypeBInputs& in, const MonteCarloOptions& mc) {
  return tumble_budget(fit, positions, in, mc, std::nullopt);
}

TumbleBudget tumble_budget(const TumbleFit& fit, std::span<const Position> positions,
                           const TypeBInputs& in, const MonteCarloOptions& mc,
                           const std::optional<CrossAxisSensitivity>& cross_axis) {
  Refit refit = make_refit(fit, positions);
  const TypeAScatter a = type_a_scatter(fit, refit);
  TypeBBounds b = type_b_bounds(in);
  double largest_v = 0;
  for (const Position* p : refit.design.used)
    largest_v = std::max(largest_v, std::fabs(p->channel[index_of(fit.axis)].mean));
  b.linearity = in.meter_linearity.value_or(hp34401a_dc_linearity());
  b.linearity_v = detail::linearity_bound_v(in, largest_v);
  // The design's own a_o term holds the cross-axis response where the data determine it.
  if (refit.design.slots.c_o < 0) {
    if (cross_axis) {
      b.cross_axis = *cross_axis;
      b.cross_axis_known = true;
    } else if (in.cross_axis_bound > 0) {
      b.cross_axis = {
          0, in.cross_axis_bound / std::sqrt(3.0), Distribution::rectangular,
          describe("declared +/- %g, %s", in.cross_axis_bound, in.cross_axis_source.c_str())};
      b.cross_axis_known = true;
    }
    refit.cross_axis_v_per_g = fit.scale_factor_v_per_g * b.cross_axis.value;
  } else {
    b.cross_axis = {fit.misalignment_o_rad.value_or(0), 0, Distribution::normal,
                    "the tumble's own d_o"};
    b.cross_axis_known = true;
  }
  TumbleBudget out = propagated_budget(refit, a, in, b);
  out.axis = fit.axis;
  if (mc.trials > 0) add_monte_carlo(out, refit, a, in, b, mc);
  return out;
}

double detail::linearity_bound_v(const TypeBInputs& in, double largest_abs_v) {
  const DcAccuracy l = in.meter_linearity.value_or(hp34401a_dc_linearity());
  return l.reading_fraction * largest_abs_v + l.range_fraction * in.meter_range_v;
}

}  // namespace calbench::calibration
