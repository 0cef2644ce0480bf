#include "calbench/calibration/kinematics.hpp"

#include <Eigen/Geometry>
#include <cmath>
#include <numbers>

namespace calbench::calibration {
namespace {

Eigen::Matrix3d to_eigen(const Matrix3& m) {
  Eigen::Matrix3d e;
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) e(r, c) = m[r][c];
  return e;
}

Matrix3 from_eigen(const Eigen::Matrix3d& e) {
  Matrix3 m{};
  for (int r = 0; r < 3; ++r)
    for (int c = 0; c < 3; ++c) m[r][c] = e(r, c);
  return m;
}

Eigen::Vector3d to_eigen(const Vector3& v) { return {v[0], v[1], v[2]}; }

}  // namespace

Matrix3 rotation_about(const Vector3& axis, double angle_deg) {
  const Eigen::Vector3d a = to_eigen(axis);
  if (!(a.norm() > 1e-12)) throw CalibrationError("rotation axis is the zero vector");
  const double angle_rad = angle_deg * std::numbers::pi / 180.0;
  return from_eigen(Eigen::AngleAxisd(angle_rad, a.normalized()).toRotationMatrix());
}

Matrix3 multiply(const Matrix3& a, const Matrix3& b) {
  return from_eigen(to_eigen(a) * to_eigen(b));
}

Matrix3 sensor_to_world(const BenchKinematics& k, double sweep_deg, double index_deg) {
  return multiply(
      multiply(rotation_about(k.sweep_axis, sweep_deg), rotation_about(k.index_axis, index_deg)),
      k.sensor_mount);
}

Vector3 specific_force_g(const BenchKinematics& k, double sweep_deg, double index_deg) {
  const Eigen::Matrix3d r = to_eigen(sensor_to_world(k, sweep_deg, index_deg));
  // Row 2 of R is R^T (0, 0, 1): the world's up direction in the sensor frame.
  const Eigen::Vector3d f = r.transpose() * Eigen::Vector3d::UnitZ();
  return {f.x(), f.y(), f.z()};
}

Vector3 canonical_pendulous_direction(Axis input, const Vector3& across) {
  const int i = index_of(input);
  const int j = (i + 1) % 3, k = (i + 2) % 3;
  double pj = across[std::size_t(j)], pk = across[std::size_t(k)];
  const double norm = std::hypot(pj, pk);
  if (!(norm > 1e-12))
    throw CalibrationError(std::string("no direction across axis ") + name_of(input) +
                           ": the tumble does not swing gravity across it");
  pj /= norm;
  pk /= norm;
  // A tie is decided with a tolerance so that a plane at 45 deg between two axes gets the same
  // sign from a single position (the plan) and from the principal axis of a sweep (the fit).
  const bool j_leads = std::fabs(pj) >= std::fabs(pk) - 1e-9;
  if (j_leads ? pj < 0 : pk < 0) {
    pj = -pj;
    pk = -pk;
  }
  Vector3 d{0, 0, 0};
  d[std::size_t(j)] = pj;
  d[std::size_t(k)] = pk;
  return d;
}

std::string check_kinematics(const BenchKinematics& k) {
  const Eigen::Vector3d s = to_eigen(k.sweep_axis);
  if (!(s.norm() > 1e-9)) return "the sweep axis is the zero vector";
  if (std::fabs(s.normalized().z()) > 1e-6)
    return "the sweep axis is not horizontal (its world z component must be 0)";
  if (!(to_eigen(k.index_axis).norm() > 1e-9)) return "the index axis is the zero vector";
  const Eigen::Matrix3d m = to_eigen(k.sensor_mount);
  if (!((m * m.transpose() - Eigen::Matrix3d::Identity()).norm() < 1e-6))
    return "the sensor mount is not orthonormal";
  if (m.determinant() < 0) return "the sensor mount is a reflection (determinant -1)";
  return {};
}

}  // namespace calbench::calibration
