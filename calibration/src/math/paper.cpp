#include "calbench/calibration/paper.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <numbers>
#include <string>

#include "tumble_geometry.hpp"

namespace calbench::calibration {
PaperConstants fit_paper(std::span<const Position> positions, Axis axis) {
  const std::string label = std::string("paper method, axis ") + name_of(axis);
  std::vector<const Position*> used;
  for (const Position& p : positions) {
    if (p.axis_under_test != axis || !p.has_output(axis)) continue;
    if (!p.angle_deg && !p.specific_force_g) continue;
    used.push_back(&p);
  }
  // The platform angle when given; otherwise the tumble angle the specific force implies.
  const bool all_angles = std::all_of(used.begin(), used.end(),
                                      [](const Position* p) { return p->angle_deg.has_value(); });
  std::vector<double> angles, outputs;
  if (!all_angles) {
    const bool all_forces = std::all_of(used.begin(), used.end(), [](const Position* p) {
      return p->specific_force_g.has_value();
    });
    if (!all_forces)
      throw CalibrationError(label +
                             ": give angle_deg (or f_x_g, f_y_g, f_z_g) on every row of the axis");
    for (double t : detail::tumble_geometry(used, axis).theta_rad)
      angles.push_back(t * 180.0 / std::numbers::pi);
  }
  for (const Position* p : used) {
    outputs.push_back(p->channel[index_of(axis)].mean);
    if (all_angles) angles.push_back(*p->angle_deg);
  }
  const std::size_t n = outputs.size();
  if (n < 3)
    throw CalibrationError(label + ": " + std::to_string(n) +
                           " positions; the method needs the full circle in equal steps");
  // Eq. 3 is the mean over a full turn only when the steps are equal: check before using it.
  std::vector<double> wrapped;
  for (double a : angles) {
    double w = std::fmod(a, 360.0);
    if (w < 0) w += 360.0;
    wrapped.push_back(w);
  }
  std::sort(wrapped.begin(), wrapped.end());
  const double step = 360.0 / double(n);
  const double tolerance = 0.01 * step;
  double smallest = 360.0, largest = 0;
  for (std::size_t k = 0; k < n; ++k) {
    const double next = k + 1 < n ? wrapped[k + 1] : wrapped.front() + 360.0;
    const double gap = next - wrapped[k];
    smallest = std::min(smallest, gap);
    largest = std::max(largest, gap);
  }
  if (largest - step > tolerance || step - smallest > tolerance) {
    char buffer[200];
    std::snprintf(
        buffer, sizeof buffer,
        ": the %zu positions are not equally spaced over the full circle (gaps %.4g to %.4g deg, "
        "%.4g expected); the mean is biased: use the tumble model",
        n, smallest, largest, step);
    throw CalibrationError(label + buffer);
  }

  PaperConstants c;
  double sum = 0;
  for (double u : outputs) sum += u;
  c.additive_v = sum / double(n);
  const auto [lo, hi] = std::minmax_element(outputs.begin(), outputs.end());
  c.multiplicative_v_per_g = (*hi - *lo) / 2.0;
  if (!(c.multiplicative_v_per_g > 0))
    throw CalibrationError(label + ": the output does not change with the angle (peak-to-peak 0)");
  return c;
}

double apply_paper(const PaperConstants& constants, double output_v) {
  return (output_v - constants.additive_v) / constants.multiplicative_v_per_g;
}

}  // namespace calbench::calibration
