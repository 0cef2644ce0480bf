#include "tumble_geometry.hpp"

#include "calbench/calibration/kinematics.hpp"

#include <cmath>
#include <numbers>

namespace calbench::calibration::detail {

TumbleGeometry tumble_geometry(const std::vector<const Position*>& used, Axis axis) {
  TumbleGeometry g;
  if (used.empty()) return g;
  // One value per position, held through the fit and its budget: allocated at that size.
  g.theta_rad.reserve(used.size());
  g.a_i.reserve(used.size());
  g.a_p.reserve(used.size());
  if (!used.front()->specific_force_g) {
    for (const Position* p : used) {
      const double t = *p->angle_deg * std::numbers::pi / 180.0;
      g.theta_rad.push_back(t);
      g.a_i.push_back(std::cos(t));
      g.a_p.push_back(std::sin(t));
    }
    return g;
  }
  // The pendulous direction is the principal direction of the force's component across the
  // input axis: for a tumble in a plane it is where gravity swings, whether or not that is a
  // sensor axis (a sweep with the index stage at 45 deg), so that (a_i, a_p) stays on the unit
  // circle the harmonic model assumes; a_o is what is left across it.
  const int i = index_of(axis);
  const int j = (i + 1) % 3;
  const int k = (i + 2) % 3;
  double sjj = 0, skk = 0, sjk = 0;
  for (const Position* p : used) {
    const Vector3& f = *p->specific_force_g;
    sjj += f[j] * f[j];
    skk += f[k] * f[k];
    sjk += f[j] * f[k];
  }
  const double angle = 0.5 * std::atan2(2 * sjk, sjj - skk);  // principal axis of the 2x2 scatter
  Vector3 across{0, 0, 0};
  across[std::size_t(j)] = std::cos(angle);
  across[std::size_t(k)] = std::sin(angle);
  Vector3 d = canonical_pendulous_direction(axis, across);
  // Where the rows also give the angle, it decides the sign: the angle grows towards the
  // pendulous direction, so that theta equals the readings' angle_deg (data written with the
  // opposite convention gets the negative direction rather than mirrored angles).
  double agreement = 0;
  bool all_angles = true;
  for (const Position* p : used) {
    if (!p->angle_deg) {
      all_angles = false;
      break;
    }
    const Vector3& f = *p->specific_force_g;
    agreement += (d[std::size_t(j)] * f[j] + d[std::size_t(k)] * f[k]) *
                 std::sin(*p->angle_deg * std::numbers::pi / 180.0);
  }
  if (all_angles && agreement < 0)
    for (double& c : d) c = -c;
  const double pj = d[std::size_t(j)], pk = d[std::size_t(k)];
  g.pendulous_direction = d;
  g.a_o.reserve(used.size());
  if (std::fabs(pj) > std::cos(1e-3)) g.pendulous = static_cast<Axis>(j);
  if (std::fabs(pk) > std::cos(1e-3)) g.pendulous = static_cast<Axis>(k);
  for (const Position* p : used) {
    const Vector3& f = *p->specific_force_g;
    const double a_p = pj * f[j] + pk * f[k];
    const double a_o = -pk * f[j] + pj * f[k];
    g.theta_rad.push_back(std::atan2(a_p, f[i]));
    g.a_i.push_back(f[i]);
    g.a_p.push_back(a_p);
    g.a_o.push_back(a_o);
  }
  return g;
}

}  // namespace calbench::calibration::detail
