#include "tumble_geometry.hpp"

#include <cmath>
#include <numbers>

namespace calbench::calibration::detail {

TumbleGeometry tumble_geometry(const std::vector<const Position*>& used, Axis axis) {
  TumbleGeometry g;
  if (used.empty()) return g;
  if (!used.front()->specific_force_g) {
    for (const Position* p : used) {
      const double t = *p->angle_deg * std::numbers::pi / 180.0;
      g.theta_rad.push_back(t);
      g.a_i.push_back(std::cos(t));
      g.a_p.push_back(std::sin(t));
    }
    return g;
  }
  const int i = index_of(axis);
  const int j = (i + 1) % 3;
  const int k = (i + 2) % 3;
  double sum_j = 0, sum_k = 0;
  for (const Position* p : used) {
    sum_j += (*p->specific_force_g)[j] * (*p->specific_force_g)[j];
    sum_k += (*p->specific_force_g)[k] * (*p->specific_force_g)[k];
  }
  const int pendulous = sum_j >= sum_k ? j : k;
  const int output = pendulous == j ? k : j;
  g.pendulous = static_cast<Axis>(pendulous);
  for (const Position* p : used) {
    const Vector3& f = *p->specific_force_g;
    g.theta_rad.push_back(std::atan2(f[pendulous], f[i]));
    g.a_i.push_back(f[i]);
    g.a_p.push_back(f[pendulous]);
    g.a_o.push_back(f[output]);
  }
  return g;
}

}  // namespace calbench::calibration::detail
