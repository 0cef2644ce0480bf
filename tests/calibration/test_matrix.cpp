#include <gtest/gtest.h>

#include "calbench/calibration/matrix.hpp"
#include "calbench/calibration/paper_example.hpp"
#include "synthetic.hpp"

namespace calbench::calibration {
namespace {

SensorModel linear_sensor() {
  SensorModel s = paper_multisensor();
  s.axis_direction = {{{1.0, 0.004, -0.002}, {-0.003, 1.0, 0.005}, {0.002, -0.004, 1.0}}};
  return s;
}

std::vector<Reading> three_plane_tumble(const SensorModel& sensor, double noise_v,
                                        NormalSource* noise) {
  std::vector<Reading> readings;
  for (Axis axis : all_axes)
    for (double a : testing::equal_steps_deg(36)) {
      Reading r;
      r.axis_under_test = axis;
      r.angle_deg = a;
      r.specific_force_g = paper_example_force_g(axis, a);
      for (Axis c : all_axes)
        r.output[index_of(c)] = sensor.noiseless_output_v(c, *r.specific_force_g) +
                                (noise ? noise_v * noise->next() : 0.0);
      readings.push_back(r);
    }
  return readings;
}

TEST(MatrixFit, NoiseFreeRecoversOffsetsAndTheFullSensitivityMatrixTo1e9) {
  const SensorModel sensor = linear_sensor();
  const MatrixFit fit = fit_matrix(group_positions(three_plane_tumble(sensor, 0, nullptr)));
  EXPECT_EQ(fit.positions, 108u);
  for (int c = 0; c < 3; ++c) {
    EXPECT_NEAR(fit.offset_v[c], sensor.channel[c].offset_v, 1e-9 * sensor.channel[c].offset_v);
    for (int k = 0; k < 3; ++k) {
      const double expected = sensor.channel[c].sensitivity_v_per_g * sensor.axis_direction[c][k];
      EXPECT_NEAR(fit.sensitivity_v_per_g[c][k], expected,
                  1e-9 * sensor.channel[c].sensitivity_v_per_g);
    }
  }
  EXPECT_LT(fit.residual_rms_g, 1e-12);
  const Vector3 f = apply_matrix(fit, sensor.noiseless_output_v(Vector3{0.6, -0.48, 0.64}));
  EXPECT_NEAR(f[0], 0.6, 1e-9);
  EXPECT_NEAR(f[1], -0.48, 1e-9);
  EXPECT_NEAR(f[2], 0.64, 1e-9);
}

TEST(MatrixFit, OnePlaneIsDegenerateGeometry) {
  std::vector<Reading> readings;
  for (const Reading& r : three_plane_tumble(linear_sensor(), 0, nullptr))
    if (r.axis_under_test == Axis::x) readings.push_back(r);
  try {
    fit_matrix(group_positions(readings));
    FAIL();
  } catch (const CalibrationError& e) {
    EXPECT_NE(std::string(e.what()).find("degenerate geometry"), std::string::npos) << e.what();
  }
}

TEST(MatrixFit, FewerPositionsThanParametersIsAnError) {
  auto readings = three_plane_tumble(linear_sensor(), 0, nullptr);
  readings.resize(4);
  EXPECT_THROW(fit_matrix(group_positions(readings)), CalibrationError);
}

TEST(MatrixFit, MonteCarloScatterMatchesReportedUncertaintyWithin20Percent) {
  const SensorModel sensor = linear_sensor();
  NormalSource noise(99);
  constexpr int trials = 300;
  std::vector<double> offset, s01;
  double reported_offset = 0, reported_s01 = 0;
  for (int t = 0; t < trials; ++t) {
    const MatrixFit fit = fit_matrix(group_positions(three_plane_tumble(sensor, 3e-4, &noise)));
    offset.push_back(fit.offset_v[1]);
    s01.push_back(fit.sensitivity_v_per_g[0][1]);
    reported_offset += fit.offset_uncertainty_v[1] / trials;
    reported_s01 += fit.sensitivity_uncertainty_v_per_g[0][1] / trials;
  }
  using testing::scatter;
  EXPECT_NEAR(reported_offset / scatter(offset), 1.0, 0.2);
  EXPECT_NEAR(reported_s01 / scatter(s01), 1.0, 0.2);
}

}  // namespace
}  // namespace calbench::calibration
