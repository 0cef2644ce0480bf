#include "calbench/calibration/calibrate.hpp"

#include <algorithm>

namespace calbench::calibration {

std::optional<Method> method_from_name(std::string_view name) {
  for (Method m : {Method::all, Method::paper, Method::tumble, Method::matrix, Method::norm})
    if (name == name_of(m)) return m;
  return std::nullopt;
}

std::string_view name_of(Method method) {
  switch (method) {
    case Method::all:
      return "all";
    case Method::paper:
      return "paper";
    case Method::tumble:
      return "tumble";
    case Method::matrix:
      return "matrix";
    case Method::norm:
      return "norm";
  }
  return "?";
}

namespace {

bool tested_with_angle(const Position& p, Axis a) {
  return p.axis_under_test == a && p.has_output(a) && (p.angle_deg || p.specific_force_g);
}

}  // namespace

CalibrationResult calibrate(std::span<const Position> positions, Method method,
                            const CalibrationOptions& options) {
  CalibrationResult result;
  const bool all = method == Method::all;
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

  if (want_axes) {
    for (Axis a : all_axes) {
      AxisCalibration axis{a, 0, 0, std::nullopt, std::nullopt};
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

  bool any_force_with_outputs = false, any_three_outputs = false;
  for (const Position& p : positions) {
    any_three_outputs = any_three_outputs || p.has_all_outputs();
    any_force_with_outputs = any_force_with_outputs || (p.has_all_outputs() && p.specific_force_g);
  }
  if (method == Method::matrix || (all && any_force_with_outputs))
    attempt("matrix", [&] { result.matrix = fit_matrix(positions); });
  if (method == Method::norm || (all && any_three_outputs))
    attempt("norm", [&] { result.norm = fit_norm(positions, options.norm); });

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
