// Internal: the tumble angle of each position, from angle_deg or from the specific force.
#pragma once

#include <optional>
#include <vector>

#include "calbench/calibration/types.hpp"

namespace calbench::calibration::detail {

struct TumbleGeometry {
  std::vector<double> theta_rad;
  std::vector<double> a_i;  // input-axis component, cos(theta) for an angle-only position
  std::vector<double> a_p;  // pendulous component, sin(theta) for an angle-only position
  std::vector<double> a_o;  // empty when the data gives no output-axis component
  std::optional<Axis> pendulous;            // when the pendulous direction is a sensor axis
  std::optional<Vector3> pendulous_direction;  // unit vector in the sensor frame
};

// With the specific force given, the pendulous direction is the principal direction of the
// force across the input axis (where the tumble swings gravity), theta = atan2(a_p, a_i), and
// a_o is the component across both.
// Angle only: a_i = cos(angle), a_p = sin(angle), a_o unknown.
// All positions must be alike: all with the force or all with an angle only.
TumbleGeometry tumble_geometry(const std::vector<const Position*>& used, Axis axis);

}  // namespace calbench::calibration::detail
