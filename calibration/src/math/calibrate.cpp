#include "calbench/calibration/calibrate.hpp"

#include <algorithm>
#include <array>
#include <atomic>
#include <cmath>
#include <exception>
#include <functional>
#include <optional>
#include <system_error>
#include <thread>
#include <vector>

#include "calbench/base/enum_names.hpp"

namespace calbench::calibration {

namespace {
constexpr base::EnumName<Method> method_names[] = {{Method::all, "all"},
                                                   {Method::paper, "paper"},
                                                   {Method::tumble, "tumble"},
                                                   {Method::matrix, "matrix"},
                                                   {Method::norm, "norm"}};
}  // namespace

std::optional<Method> method_from_name(std::string_view name) {
  return base::value_in(method_names, name);
}

std::string_view name_of(Method method) { return base::name_in(method_names, method); }

namespace {

bool tested_with_angle(const Position& p, Axis a) {
  return p.axis_under_test == a && p.has_output(a) && (p.angle_deg || p.specific_force_g);
}

const char* channel_name(int c) {
  static constexpr const char* names[] = {"u_x", "u_y", "u_z"};
  return names[c];
}

// Pooled within-position variance of channel c over the given positions (volts^2) and its dof.
std::pair<double, double> pooled_scatter(const std::vector<const Position*>& used, int c) {
  double ss = 0, dof = 0;
  for (const Position* p : used) {
    const ChannelStats& s = p->channel[std::size_t(c)];
    if (s.count >= 2 && std::isfinite(s.std_dev)) {
      ss += double(s.count - 1) * s.std_dev * s.std_dev;
      dof += double(s.count - 1);
    }
  }
  return {dof > 0 ? ss / dof : 0.0, dof};
}

// What noise alone leaves in the residual of a position mean: the pooled scatter over its
// readings (or, with one reading per position, the meter's noise specification), the meter's
// resolution and the scatter of the stage angle through the slope of the output.
struct NoiseModel {
  double u_resolution_v = 0;
  double u_angle_rad = 0;
  double adder_v = 0;
};

NoiseModel noise_model(const TypeBInputs& in) {
  NoiseModel m;
  constexpr double rad_per_deg = 3.14159265358979323846 / 180.0;
  try {
    if (!in.meter_accuracy) {
      m.u_resolution_v =
          0.5 * hp34401a_resolution_v(in.meter_range_v, in.meter_nplc) / std::sqrt(3.0);
      m.adder_v = hp34401a_noise_adder_v(in.meter_range_v, in.meter_nplc);
    }
  } catch (const CalibrationError&) {
  }
  const double enc = 0.5 * in.encoder_resolution_deg * rad_per_deg / std::sqrt(3.0);
  const double tol = in.angle_tolerance_deg * rad_per_deg / std::sqrt(3.0);
  const double rep = in.angle_repeatability_deg * rad_per_deg;
  m.u_angle_rad = std::sqrt(enc * enc + tol * tol + rep * rep);
  return m;
}

// slope_v_per_rad[i]: how fast position i's output moves with the stage angle.
NoiseReference noise_reference(const std::vector<const Position*>& used, int c,
                               const std::vector<double>& slope_v_per_rad, const NoiseModel& m) {
  const auto [pooled_var, dof] = pooled_scatter(used, c);
  NoiseReference ref;
  ref.dof = dof > 0 ? dof : infinite_dof;
  ref.basis = dof > 0 ? "scatter within positions (pooled, F test)"
                      : "meter specification noise (chi-square test)";
  for (std::size_t i = 0; i < used.size(); ++i) {
    const double n = double(std::max<std::size_t>(1, used[i]->channel[std::size_t(c)].count));
    const double random = dof > 0 ? pooled_var / n : m.adder_v * m.adder_v / 3.0 / n;
    const double angle = slope_v_per_rad[i] * m.u_angle_rad;
    ref.sigma_v.push_back(std::sqrt(random + m.u_resolution_v * m.u_resolution_v + angle * angle));
  }
  return ref;
}

ModelCheck check_tumble(const TumbleFit& fit, std::span<const Position> positions,
                        const NoiseModel& m) {
  std::vector<const Position*> used;
  std::vector<std::size_t> index;
  for (std::size_t i = 0; i < positions.size(); ++i) {
    const Position& p = positions[i];
    if (p.axis_under_test == fit.axis && p.has_output(fit.axis) &&
        (p.specific_force_g || p.angle_deg)) {
      used.push_back(&p);
      index.push_back(i);
    }
  }
  ModelCheck check;
  if (used.size() != fit.residual_v.size()) return check;
  std::vector<double> slope;
  for (double a : fit.angle_deg)
    slope.push_back(
        std::fabs(fit.scale_factor_v_per_g * std::sin(a * 3.14159265358979323846 / 180.0)));
  const NoiseReference ref = noise_reference(used, index_of(fit.axis), slope, m);
  check.lack_of_fit = check_lack_of_fit(fit.residual_v, ref, double(fit.degrees_of_freedom));
  for (Outlier o : find_outliers(fit.residual_v, ref.sigma_v)) {
    const std::size_t i = o.position;
    o.position = index[i];
    o.line = used[i]->first_line;
    o.channel = channel_name(index_of(fit.axis));
    o.angle_deg = fit.angle_deg[i];
    check.outliers.push_back(o);
  }
  return check;
}

ModelCheck check_matrix(const MatrixFit& fit, std::span<const Position> positions,
                        const NoiseModel& m) {
  std::vector<const Position*> used;
  for (std::size_t i : fit.position_index) used.push_back(&positions[i]);
  ModelCheck check;
  double chi2 = 0, dof = 0, reference_dof = 0;
  bool usable = true, infinite_reference = false;
  std::string basis;
  for (int c = 0; c < 3; ++c) {
    std::vector<double> slope;
    for (const Position* p : used) {
      const double fc = (*p->specific_force_g)[std::size_t(c)];
      slope.push_back(std::fabs(fit.sensitivity_v_per_g[std::size_t(c)][std::size_t(c)]) *
                      std::sqrt(std::max(0.0, 1 - fc * fc)));
    }
    const NoiseReference ref = noise_reference(used, c, slope, m);
    const std::size_t terms = 4 + fit.second_order[std::size_t(c)].size();
    const double channel_dof = double(used.size()) - double(terms);
    const LackOfFit one = check_lack_of_fit(fit.residual_v[std::size_t(c)], ref, channel_dof);
    if (!one.p_value) usable = false;
    chi2 += one.statistic * channel_dof;
    dof += channel_dof;
    if (std::isinf(ref.dof))
      infinite_reference = true;
    else
      reference_dof += ref.dof;
    basis = ref.basis;
    for (Outlier o : find_outliers(fit.residual_v[std::size_t(c)], ref.sigma_v)) {
      const std::size_t i = o.position;
      o.position = fit.position_index[i];
      o.line = used[i]->first_line;
      o.channel = channel_name(c);
      o.angle_deg = used[i]->angle_deg;
      check.outliers.push_back(o);
    }
  }
  LackOfFit& l = check.lack_of_fit;
  l.basis = basis + ", three channels together";
  l.dof = dof;
  l.reference_dof = infinite_reference ? infinite_dof : reference_dof;
  conclude_lack_of_fit(l, chi2, usable && dof > 0);
  return check;
}

// The matrix model the checks trust (or the 12-parameter one where none is trusted).
const MatrixFit* response_model(const CalibrationResult& result) {
  if (result.trusted_three_axis_model == "matrix_extended" && result.matrix_extended)
    return &*result.matrix_extended;
  return result.matrix ? &*result.matrix : nullptr;
}

// One model's budget: computed into its own slot of the result, so that budgets can run at once.
struct BudgetJob {
  int listed = 0;              // where its failure goes in not_computed (the older, serial order)
  std::string what;            // "uncertainty budget ...", as not_computed names it
  std::function<void()> run;   // writes its own slot; may throw CalibrationError
  std::exception_ptr failure;  // what run() threw
};

// Runs the jobs on up to `threads` threads (the calling thread among them), in their order. The
// numbers do not depend on the count: each budget's Monte Carlo draws from its own generator,
// seeded from the options, and nothing else is shared but what the jobs only read.
void run_budget_jobs(std::vector<BudgetJob>& jobs, std::size_t threads) {
  std::atomic<std::size_t> next{0};
  const auto work = [&] {
    for (std::size_t i; (i = next.fetch_add(1)) < jobs.size();) {
      try {
        jobs[i].run();
      } catch (...) {
        jobs[i].failure = std::current_exception();
      }
    }
  };
  std::vector<std::jthread> helpers;
  for (std::size_t t = 1; t < std::min(threads, jobs.size()); ++t) {
    try {
      helpers.emplace_back(work);
    } catch (const std::system_error&) {
      break;  // no thread to be had: the ones there are do the rest
    }
  }
  work();
}

// Every model's budget, after the fits: the tumble's and the paper's use the matrix model's
// cross-axis sensitivity for the first-order levelling term. A failure is recorded in
// not_computed in the order the budgets are listed here, whatever order they ran in; under a
// named method the first one is thrown.
void add_budgets(CalibrationResult& result, std::span<const Position> positions,
                 const CalibrationOptions& options, bool all) {
  const MatrixFit* response = response_model(result);
  // Longest first (the norm's and the matrix models' Monte Carlo, then the tumbles'): two
  // threads then end at about the same time.
  std::vector<BudgetJob> jobs;
  const auto add = [&](int listed, std::string what, std::function<void()> run) {
    jobs.push_back({listed, std::move(what), std::move(run), nullptr});
  };
  // The norm model's response to a tilt or an angle: the 12-parameter model's linear part (a
  // plane's tilt constant is orthogonal to it over full turns) with each axis's K2 from its
  // tumble (one plane each, where the tilt's constant is that plane's own A0). The norm model's
  // misfit to a K2 is what moves it when a tilt shifts each plane's ring of forces; the
  // extended model's second-order terms would take up the campaign's own tilt constants.
  std::optional<MatrixFit> norm_response;
  if (result.matrix) {
    norm_response = *result.matrix;
    for (const auto& axis : result.axes) {
      if (!axis || !axis->tumble || !axis->tumble->k2_g_per_g2) continue;
      const int c = index_of(axis->axis);
      norm_response->second_order[std::size_t(c)].push_back(
          {c, c, axis->tumble->scale_factor_v_per_g * *axis->tumble->k2_g_per_g2, 0});
    }
  } else if (response) {
    norm_response = *response;
  }
  if (result.norm && norm_response)
    add(3, "uncertainty budget norm", [&] {
      result.norm_budget =
          norm_budget(*result.norm, *norm_response, positions, options.type_b, options.monte_carlo);
    });
  if (result.matrix)
    add(1, "uncertainty budget matrix", [&] {
      result.matrix_budget =
          matrix_budget(*result.matrix, positions, options.type_b, options.monte_carlo);
    });
  if (result.matrix_extended)
    add(2, "uncertainty budget matrix_extended", [&] {
      result.matrix_extended_budget =
          matrix_budget(*result.matrix_extended, positions, options.type_b, options.monte_carlo);
    });
  std::array<std::optional<CrossAxisSensitivity>, 3> cross;
  for (auto& slot : result.axes) {
    if (!slot || !slot->tumble) continue;
    AxisCalibration* const axis = &*slot;
    const std::optional<CrossAxisSensitivity>* const axis_cross =
        &(cross[std::size_t(index_of(axis->axis))] =
              response ? std::optional(cross_axis_from_matrix(*response, *axis->tumble))
                       : std::nullopt);
    const std::string suffix = std::string(" ") + name_of(axis->axis);
    add(0, "uncertainty budget" + suffix, [&, axis, axis_cross] {
      axis->budget =
          tumble_budget(*axis->tumble, positions, options.type_b, options.monte_carlo, *axis_cross);
    });
    if (axis->paper)
      add(0, "uncertainty budget paper" + suffix, [&, axis, axis_cross] {
        axis->paper_budget = paper_budget(*axis->paper, *axis->tumble, positions, options.type_b,
                                          options.monte_carlo, *axis_cross);
      });
  }
  run_budget_jobs(jobs, std::max<std::size_t>(options.threads, 1));

  std::stable_sort(jobs.begin(), jobs.end(),
                   [](const BudgetJob& a, const BudgetJob& b) { return a.listed < b.listed; });
  for (BudgetJob& job : jobs) {
    if (!job.failure) continue;
    if (!all) std::rethrow_exception(job.failure);
    try {
      std::rethrow_exception(job.failure);
    } catch (const CalibrationError& e) {
      result.not_computed.push_back({job.what, e.what()});
    }
  }
}

}  // namespace

CalibrationResult calibrate(std::span<const Position> positions, Method method,
                            const CalibrationOptions& options) {
  CalibrationResult result;
  const bool all = method == Method::all;
  const NoiseModel noise = noise_model(options.type_b);
  const bool want_axes = all || method == Method::paper || method == Method::tumble;

  // Runs one method; under Method::all a failure is recorded, under a named method it throws.
  auto attempt = [&](const std::string& what, auto&& run) {
    if (!all) {
      run();
      return;
    }
    try {
      run();
    } catch (const CalibrationError& e) {
      result.not_computed.push_back({what, e.what()});
    }
  };

  bool any_force_with_outputs = false, any_three_outputs = false;
  for (const Position& p : positions) {
    any_three_outputs = any_three_outputs || p.has_all_outputs();
    any_force_with_outputs = any_force_with_outputs || (p.has_all_outputs() && p.specific_force_g);
  }
  // The norm fit depends on the positions alone: it runs first, while no other result is held,
  // so that its minimiser's n x 9 Jacobian and that Jacobian's QR do not add to them (on a
  // long run they are the largest block held). Its failure keeps its place, last, in
  // not_computed.
  std::optional<NotComputed> norm_failure;
  if (method == Method::norm || (all && any_three_outputs)) {
    attempt("norm", [&] { result.norm = fit_norm(positions, options.norm); });
    if (!result.norm && !result.not_computed.empty()) {
      norm_failure = std::move(result.not_computed.back());
      result.not_computed.pop_back();
    }
  }

  if (want_axes) {
    for (Axis a : all_axes) {
      AxisCalibration axis;
      axis.axis = a;
      for (const Position& p : positions)
        if (tested_with_angle(p, a)) {
          ++axis.positions;
          axis.readings += p.channel[index_of(a)].count;
        }
      if (axis.positions == 0) continue;
      const std::string suffix = std::string(" ") + name_of(a);
      if (all || method == Method::paper)
        attempt("paper" + suffix, [&] { axis.paper = fit_paper(positions, a); });
      if (all || method == Method::tumble)
        attempt("tumble" + suffix, [&] { axis.tumble = fit_tumble(positions, a, options.tumble); });
      if (axis.tumble) axis.tumble_check = check_tumble(*axis.tumble, positions, noise);
      if (axis.paper || axis.tumble) result.axes[std::size_t(index_of(a))] = std::move(axis);
    }
    if (!all) {
      bool any = false;
      for (const auto& a : result.axes) any = any || a.has_value();
      if (!any)
        throw CalibrationError(std::string(name_of(method)) +
                               " method: no row has an axis under test, an angle (or f_x_g, f_y_g, "
                               "f_z_g) and that axis's output");
    }
  }

  if (method == Method::matrix || (all && any_force_with_outputs)) {
    attempt("matrix", [&] { result.matrix = fit_matrix(positions); });
    if (result.matrix) {
      result.matrix_check = check_matrix(*result.matrix, positions, noise);
      attempt("matrix_extended", [&] { result.matrix_extended = fit_matrix_extended(positions); });
    }
    if (result.matrix_extended)
      result.matrix_extended_check = check_matrix(*result.matrix_extended, positions, noise);
    // Trust the simplest model the data do not reject.
    const auto checked = [](const std::optional<ModelCheck>& c) {
      return c && c->lack_of_fit.p_value.has_value();
    };
    if (result.matrix && checked(result.matrix_check) &&
        !result.matrix_check->lack_of_fit.rejected) {
      result.trusted_three_axis_model = "matrix";
      result.trust_reason = "the 12-parameter model fits within the noise";
    } else if (result.matrix_extended && checked(result.matrix_extended_check) &&
               !result.matrix_extended_check->lack_of_fit.rejected) {
      result.trusted_three_axis_model = "matrix_extended";
      result.trust_reason = checked(result.matrix_check)
                                ? "the 12-parameter model is rejected by its lack-of-fit check; "
                                  "the model with the second-order terms fits within the noise"
                                : "the 12-parameter model could not be checked";
    } else if (result.matrix) {
      result.trust_reason =
          checked(result.matrix_check)
              ? "every three-axis model is rejected by its lack-of-fit check: the data hold "
                "something none of them models (see the outliers and residuals)"
              : "not checked: no noise reference (one reading per position and no meter noise)";
    }
  }
  if (options.uncertainty_budget) add_budgets(result, positions, options, all);
  if (norm_failure) result.not_computed.push_back(std::move(*norm_failure));

  if (all && !result.matrix && !result.norm &&
      std::none_of(result.axes.begin(), result.axes.end(),
                   [](const auto& a) { return a.has_value(); })) {
    std::string why = "no calibration method applies to this data";
    for (const NotComputed& n : result.not_computed) why += "; " + n.what + ": " + n.reason;
    throw CalibrationError(why);
  }
  return result;
}

}  // namespace calbench::calibration
