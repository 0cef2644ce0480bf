#include <gtest/gtest.h>

#include <cmath>

#include "calbench/calibration/kinematics.hpp"

using namespace calbench::calibration;

namespace {
void expect_near(const Vector3& a, const Vector3& b, double tol = 1e-12) {
  for (int i = 0; i < 3; ++i) EXPECT_NEAR(a[i], b[i], tol) << "component " << i;
}
}  // namespace

TEST(Kinematics, AtZeroTheSensorZAxisPointsUpAndReadsPlusOneG) {
  expect_near(specific_force_g(BenchKinematics{}, 0, 0), {0, 0, 1});
}

TEST(Kinematics, SweepAboutWorldXTurnsZTowardsY) {
  const BenchKinematics k;  // sweep about x, index about z
  expect_near(specific_force_g(k, 90, 0), {0, 1, 0});
  expect_near(specific_force_g(k, 180, 0), {0, 0, -1});
  const double t = 30 * M_PI / 180;
  expect_near(specific_force_g(k, 30, 0), {0, std::sin(t), std::cos(t)});
}

TEST(Kinematics, IndexNinetyBringsXIntoTheSweepPlane) {
  const BenchKinematics k;
  expect_near(specific_force_g(k, 90, 90), {1, 0, 0});
  expect_near(specific_force_g(k, -90, 90), {-1, 0, 0});
  // With the index at 90 the y axis lies along the sweep axis: it never sees gravity.
  for (double s = 0; s < 360; s += 15) EXPECT_NEAR(specific_force_g(k, s, 90)[1], 0, 1e-12);
}

TEST(Kinematics, ForceHasUnitNormForAnyAngles) {
  BenchKinematics k;
  k.sweep_axis = {0.6, 0.8, 0};
  k.index_axis = {0.2, -0.3, 0.9};
  k.sensor_mount = rotation_about({1, 1, 1}, 40);
  for (double s = -350; s < 360; s += 37)
    for (double i = -180; i < 180; i += 29) {
      const Vector3 f = specific_force_g(k, s, i);
      EXPECT_NEAR(std::hypot(f[0], f[1], f[2]), 1.0, 1e-12);
    }
}

TEST(Kinematics, MountRotationIsAppliedInTheIndexFrame) {
  BenchKinematics k;
  // Sensor x mounted where the index table's z is: x reads +1 g at rest.
  k.sensor_mount = rotation_about({0, 1, 0}, -90);
  expect_near(specific_force_g(k, 0, 0), {1, 0, 0});
}

TEST(Kinematics, ChecksRejectBadGeometry) {
  BenchKinematics k;
  EXPECT_EQ(check_kinematics(k), "");
  k.sweep_axis = {0, 0, 1};
  EXPECT_NE(check_kinematics(k).find("not horizontal"), std::string::npos);
  k = {};
  k.index_axis = {0, 0, 0};
  EXPECT_NE(check_kinematics(k).find("index axis"), std::string::npos);
  k = {};
  k.sensor_mount = {{{1, 0, 0}, {0, 1, 0}, {0, 0, -1}}};
  EXPECT_NE(check_kinematics(k).find("reflection"), std::string::npos);
  k.sensor_mount = {{{2, 0, 0}, {0, 1, 0}, {0, 0, 1}}};
  EXPECT_NE(check_kinematics(k).find("orthonormal"), std::string::npos);
  EXPECT_THROW(rotation_about({0, 0, 0}, 10), CalibrationError);
}
