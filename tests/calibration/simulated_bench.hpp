// An independent simulated bench for the budgets' coverage (issue 23, Done when): each campaign
// draws the meters' gain, offset and linearity from the 34401A's stated specification, tilts the
// stage's rotation axis by up to 0.5 deg, gives the sensor 1 % cross-axis sensitivity, jitters
// every position's angle and draws the local g; the truth of every budgeted value is what its
// model gives on the same campaign's error-free data (the measurand as the model defines it).
#pragma once

#include <cmath>
#include <cstdint>
#include <map>
#include <random>
#include <string>
#include <vector>

#include "calbench/calibration/calibrate.hpp"
#include "calbench/calibration/paper_example.hpp"
#include "calbench/calibration/sensor_model.hpp"

namespace calbench::calibration::testing {

struct BenchSettings {
  int campaigns = 300;
  std::size_t monte_carlo_trials = 10000;
  std::uint64_t seed = 23;
  double tilt_bound_deg = 0.5;
  double cross_axis = 0.01;          // every off-diagonal of the sensor's axis directions, +/-
  double repeatability_deg = 0.002;  // the stage's angle scatter (normal), as declared
  double encoder_deg = 0.001;        // one count; the angle is off by up to half of it
  double local_gravity_m_s2 = 9.8105;
  double local_gravity_u_m_s2 = 1e-5;
  int readings_per_position = 5;
  double integration_time_s = 0.2;
};

// What the bench declares to the budget: the same bounds the campaigns draw from.
inline TypeBInputs bench_inputs(const BenchSettings& s) {
  TypeBInputs in;  // 34401A, 10 V range, 1 year, NPLC 10, autozero on
  in.encoder_resolution_deg = s.encoder_deg;
  in.angle_repeatability_deg = s.repeatability_deg;
  in.stage_source = "simulated stage";
  in.levelling_bound_deg = s.tilt_bound_deg;
  in.levelling_source = "simulated levelling";
  in.cross_axis_bound = s.cross_axis;
  in.cross_axis_source = "simulated sensor";
  in.local_gravity_m_s2 = s.local_gravity_m_s2;
  in.local_gravity_u_m_s2 = s.local_gravity_u_m_s2;
  in.gravity_source = "simulated survey";
  return in;
}

// How often each budgeted value's 95 % intervals held the truth.
struct Coverage {
  int campaigns = 0;
  int lpu_inside = 0;  // |value - truth| <= U
  int mc_inside = 0;   // low_95 <= truth <= high_95
  int mc_campaigns = 0;
  // Sum over campaigns of ((value - truth) / u_c)^2: its mean is 1 where u_c is the error's
  // standard deviation (a finer test of the rows than the count inside U).
  double z2_sum = 0;
};

// Every model's budgets of a result, by "model/quantity".
inline std::map<std::string, const ParameterBudget*> budgets_of(const CalibrationResult& r) {
  std::map<std::string, const ParameterBudget*> out;
  const auto add = [&](const std::string& model, const std::vector<ParameterBudget>& list) {
    for (const ParameterBudget& b : list) out[model + "/" + b.parameter] = &b;
  };
  for (const auto& a : r.axes) {
    if (!a) continue;
    const std::string axis(1, name_of(a->axis));
    if (a->budget) {
      add("tumble " + axis, a->budget->parameters);
      out["tumble " + axis + "/" + a->budget->scale_factor_v_per_m_s2.parameter] =
          &a->budget->scale_factor_v_per_m_s2;
    }
    if (a->paper_budget) add("paper " + axis, a->paper_budget->parameters);
  }
  if (r.matrix_budget) add("matrix", r.matrix_budget->parameters);
  if (r.matrix_extended_budget) add("matrix_extended", r.matrix_extended_budget->parameters);
  if (r.norm_budget) add("norm", r.norm_budget->parameters);
  return out;
}

// One campaign's readings: with errors (noisy) or the error-free truth's.
struct Campaign {
  SensorModel sensor;
  double gravity_m_s2 = 9.8105;
  std::array<double, 3> gain{}, offset_v{}, even_v{}, odd_v{}, lo_v{}, hi_v{};
  double tilt_rad = 0;
};

// Which of a campaign's errors its readings hold (all of them, or none: the truth's data); one
// alone shows what that error does to a value (bench_budget_coverage --explain).
struct ErrorSources {
  bool meter = true;   // gain, offset, linearity
  bool angles = true;  // encoder and repeatability
  bool tilt = true;
  bool noise = true;  // the readings' noise, and several readings per position
  static ErrorSources none() { return {false, false, false, false}; }
};

// The readings with the errors `drawn` drawn from the engine (in one order: a copy of the
// engine gives the same draws) and those of them `applied` in the readings: with fewer applied
// than drawn, each source's own share of the same realisation. Noise drawn but not applied
// keeps the readings per position, all equal.
inline std::vector<Reading> campaign_readings(const Campaign& c, const BenchSettings& s,
                                              const ErrorSources& drawn,
                                              const ErrorSources& applied, std::mt19937_64& engine);

inline std::vector<Reading> campaign_readings(const Campaign& c, const BenchSettings& s,
                                              const ErrorSources& e, std::mt19937_64& engine) {
  return campaign_readings(c, s, e, e, engine);
}

inline std::vector<Reading> campaign_readings(const Campaign& c, const BenchSettings& s,
                                              bool with_errors, std::mt19937_64& engine) {
  return campaign_readings(c, s, with_errors ? ErrorSources{} : ErrorSources::none(), engine);
}

inline std::vector<Reading> campaign_readings(const Campaign& c, const BenchSettings& s,
                                              const ErrorSources& drawn,
                                              const ErrorSources& applied,
                                              std::mt19937_64& engine) {
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  std::vector<Reading> readings;
  for (Axis axis : all_axes) {
    Vector3 w{0, 0, 0};  // the rotation axis: e_i x e_(i+1)
    w[std::size_t((index_of(axis) + 2) % 3)] = 1;
    for (int k = 0; k < 36; ++k) {
      const double angle = 10.0 * k;
      double actual = angle;
      if (drawn.angles) {
        const double error_deg =
            0.5 * s.encoder_deg * unit(engine) + s.repeatability_deg * normal(engine);
        if (applied.angles) actual += error_deg;
      }
      Vector3 f = paper_example_force_g(axis, actual);
      const double cb = applied.tilt ? std::cos(c.tilt_rad) : 1.0;
      const double sb = applied.tilt ? std::sin(c.tilt_rad) : 0.0;
      for (int j = 0; j < 3; ++j)
        f[std::size_t(j)] = cb * f[std::size_t(j)] + sb * w[std::size_t(j)];
      const int count = drawn.noise ? s.readings_per_position : 1;
      for (int r = 0; r < count; ++r) {
        Reading row;
        row.axis_under_test = axis;
        row.angle_deg = angle;
        row.specific_force_g = paper_example_force_g(axis, angle);
        for (Axis ch : all_axes) {
          const auto i = std::size_t(index_of(ch));
          double v = c.sensor.noiseless_output_v(ch, f);
          if (applied.meter) {
            const double x = (v - 0.5 * (c.lo_v[i] + c.hi_v[i])) / (0.5 * (c.hi_v[i] - c.lo_v[i]));
            v = (1 + c.gain[i]) * v + c.offset_v[i] + c.even_v[i] * 0.5 * (3 * x * x - 1) +
                c.odd_v[i] * 0.5 * x * (5 * x * x - 3);
          }
          if (drawn.noise) {
            const double noise_v =
                c.sensor.reading_noise_v(ch, s.integration_time_s) * normal(engine);
            if (applied.noise) v += noise_v;
          }
          row.output[i] = v;
        }
        readings.push_back(row);
      }
    }
  }
  return readings;
}

inline Campaign draw_campaign(const BenchSettings& s, const TypeBInputs& in,
                              std::mt19937_64& engine) {
  std::uniform_real_distribution<double> unit(-1.0, 1.0);
  std::normal_distribution<double> normal(0.0, 1.0);
  Campaign c;
  c.sensor = paper_example_sensor();
  for (int r = 0; r < 3; ++r)
    for (int k = 0; k < 3; ++k)
      if (r != k)
        c.sensor.axis_direction[std::size_t(r)][std::size_t(k)] =
            s.cross_axis * (unit(engine) < 0 ? -1 : 1);
  c.gravity_m_s2 = s.local_gravity_m_s2 + s.local_gravity_u_m_s2 * normal(engine);
  // The sensor's sensitivity is fixed in V/(m/s^2): in V per local g it follows g.
  for (auto& ch : c.sensor.channel) ch.sensitivity_v_per_g *= c.gravity_m_s2 / s.local_gravity_m_s2;
  const DcAccuracy a = in.accuracy();
  const DcAccuracy l = hp34401a_dc_linearity();
  for (std::size_t i = 0; i < 3; ++i) {
    const double k1 = c.sensor.channel[i].sensitivity_v_per_g;
    const double mid = c.sensor.channel[i].offset_v + 0.0;
    c.lo_v[i] = mid - 1.02 * k1;
    c.hi_v[i] = mid + 1.02 * k1;
    const double linearity = l.reading_fraction * c.hi_v[i] + l.range_fraction * in.meter_range_v;
    c.gain[i] = a.reading_fraction * unit(engine);
    c.offset_v[i] = a.range_fraction * in.meter_range_v * unit(engine);
    c.even_v[i] = 0.5 * linearity * unit(engine);
    c.odd_v[i] = 0.5 * linearity * unit(engine);
  }
  constexpr double rad = 3.14159265358979323846 / 180.0;
  c.tilt_rad = s.tilt_bound_deg * rad * unit(engine);
  return c;
}

// Which error source of the bench a budget row stands for ("" for none the bench draws: the
// resolution, which the bench does not quantise, and rows of other inputs).
inline std::string source_of_row(const BudgetContribution& r) {
  const std::string& s = r.source;
  if (r.kind == "A" || s.starts_with("meter noise adder")) return "noise";
  if (s.starts_with("meter gain") || s.starts_with("meter offset") ||
      s.starts_with("meter linearity") || s.starts_with("meter autozero"))
    return "meter";
  if (s.starts_with("stage ")) return "angles";
  if (s.starts_with("levelling")) return "tilt";
  return "";
}

// Over campaigns, sums of one value's squared error and of its budget's squared standard
// uncertainty (its counted rows for one source, or u_c).
struct SourceSpread {
  int campaigns = 0;
  double error2 = 0;
  double u2 = 0;
};

// Per value whose key starts with `prefix` and per error source ("meter", "angles", "tilt",
// "noise"): the error that source gives alone (its share of the campaign's own draws) and the
// budget's rows for that source; "all": the campaign's error and u_c; "rest": the error less
// the sources' sum (zero for a model linear in them) against the rows of no source the bench
// draws. The budgets are the law of propagation's.
inline std::map<std::string, std::map<std::string, SourceSpread>> source_spreads(
    const BenchSettings& settings, const std::string& prefix, Method method) {
  const TypeBInputs in = bench_inputs(settings);
  std::mt19937_64 engine(settings.seed);
  CalibrationOptions options;
  options.type_b = in;
  options.monte_carlo.trials = 0;
  // The budgeted values of a calibration, by budgets_of's keys.
  const auto values_of = [&](const std::vector<Reading>& readings) {
    const CalibrationResult r = calibrate(group_positions(readings), method, options);
    std::map<std::string, double> out;
    for (const auto& [key, b] : budgets_of(r)) out[key] = b->value;
    return out;
  };
  const std::pair<const char*, ErrorSources> alone[] = {{"meter", {true, false, false, false}},
                                                        {"angles", {false, true, false, false}},
                                                        {"tilt", {false, false, true, false}},
                                                        {"noise", {false, false, false, true}}};
  std::map<std::string, std::map<std::string, SourceSpread>> sums;
  for (int t = 0; t < settings.campaigns; ++t) {
    const Campaign c = draw_campaign(settings, in, engine);
    const std::mt19937_64 realisation = engine;  // each source alone: its share of these draws
    const auto noisy = campaign_readings(c, settings, true, engine);
    const auto clean = campaign_readings(c, settings, false, engine);
    const CalibrationResult measured = calibrate(group_positions(noisy), method, options);
    const auto truths = values_of(clean);
    std::map<std::string, std::map<std::string, double>> one;  // source -> key -> value
    for (const auto& [name, sources] : alone) {
      std::mt19937_64 same = realisation;
      one[name] = values_of(campaign_readings(c, settings, {}, sources, same));
    }
    for (const auto& [key, b] : budgets_of(measured)) {
      if (!key.starts_with(prefix) || !truths.contains(key)) continue;
      const double truth = truths.at(key);
      const auto add = [&](const std::string& name, double error, double u2) {
        SourceSpread& s = sums[key][name];
        ++s.campaigns;
        s.error2 += error * error;
        s.u2 += u2;
      };
      add("all", b->value - truth, std::pow(b->combined_standard_uncertainty, 2));
      std::map<std::string, double> u2;
      for (const BudgetContribution& r : b->contributions)
        if (r.counted) u2[source_of_row(r)] += r.contribution * r.contribution;
      double sum_alone = 0;
      for (const auto& [name, sources] : alone) {
        const double error = one[name].contains(key) ? one[name].at(key) - truth : 0.0;
        sum_alone += error;
        add(name, error, u2[name]);
      }
      add("rest", b->value - truth - sum_alone, u2[""]);
    }
  }
  return sums;
}

// The study: per "model/quantity", how often its intervals held the truth.
inline std::map<std::string, Coverage> coverage_study(const BenchSettings& s) {
  const TypeBInputs in = bench_inputs(s);
  std::mt19937_64 engine(s.seed);
  std::map<std::string, Coverage> out;
  CalibrationOptions options;
  options.type_b = in;
  options.monte_carlo.trials = s.monte_carlo_trials;
  CalibrationOptions truth_options = options;
  truth_options.monte_carlo.trials = 0;
  for (int t = 0; t < s.campaigns; ++t) {
    const Campaign c = draw_campaign(s, in, engine);
    const std::vector<Reading> noisy = campaign_readings(c, s, true, engine);
    const std::vector<Reading> clean = campaign_readings(c, s, false, engine);
    options.monte_carlo.seed = 1000 + std::uint64_t(t);
    const CalibrationResult measured = calibrate(group_positions(noisy), Method::all, options);
    const CalibrationResult truth = calibrate(group_positions(clean), Method::all, truth_options);
    const auto truths = budgets_of(truth);
    for (const auto& [key, b] : budgets_of(measured)) {
      const auto it = truths.find(key);
      if (it == truths.end()) continue;
      double true_value = it->second->value;
      // The SI scale factor's truth is the sensor's V/(m/s^2), K1 over the true local g.
      if (key.ends_with("scale_factor_v_per_m_s2"))
        true_value *= s.local_gravity_m_s2 / c.gravity_m_s2;
      Coverage& cov = out[key];
      ++cov.campaigns;
      if (std::fabs(b->value - true_value) <= b->expanded_uncertainty) ++cov.lpu_inside;
      if (b->combined_standard_uncertainty > 0)
        cov.z2_sum += std::pow((b->value - true_value) / b->combined_standard_uncertainty, 2);
      if (b->monte_carlo) {
        ++cov.mc_campaigns;
        if (b->monte_carlo->low_95 <= true_value && true_value <= b->monte_carlo->high_95)
          ++cov.mc_inside;
      }
    }
  }
  return out;
}

}  // namespace calbench::calibration::testing
