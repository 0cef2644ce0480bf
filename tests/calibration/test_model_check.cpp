// Issue 11, part 2: honest models. The 12-parameter matrix model is biased by K2 (noise-free its
// offsets are off by exactly K1 K2 <f_i^2>) and its lack-of-fit check must say so; the model
// with the second-order terms must recover the offsets; outliers are flagged, never dropped.
#include <gtest/gtest.h>

#include <cmath>

#include "calbench/calibration/calibrate.hpp"
#include "synthetic.hpp"

namespace calbench::calibration {
namespace {

using testing::k2_sensor;
using testing::three_plane_readings;

CalibrationOptions lpu_only() {
  CalibrationOptions o;
  o.monte_carlo.trials = 0;
  return o;
}

TEST(ModelCheck, SecondOrderSensorRejectsThe12ParameterModelAndTheExtendedOneRecoversOffsets) {
  const SensorModel sensor = k2_sensor();
  const auto positions = group_positions(three_plane_readings(sensor, 50e-6, 5, 3));
  const CalibrationResult r = calibrate(positions, Method::all, lpu_only());
  ASSERT_TRUE(r.matrix && r.matrix_extended && r.matrix_check && r.matrix_extended_check);

  EXPECT_TRUE(r.matrix_check->lack_of_fit.rejected);
  ASSERT_TRUE(r.matrix_check->lack_of_fit.p_value);
  EXPECT_LT(*r.matrix_check->lack_of_fit.p_value, 1e-6);
  EXPECT_FALSE(r.matrix_extended_check->lack_of_fit.rejected)
      << "statistic " << r.matrix_extended_check->lack_of_fit.statistic;
  EXPECT_EQ(r.trusted_three_axis_model, "matrix_extended");
  EXPECT_NE(r.trust_reason.find("rejected"), std::string::npos);

  for (int c = 0; c < 3; ++c) {
    const double truth = sensor.channel[std::size_t(c)].offset_v;
    const MatrixFit& e = *r.matrix_extended;
    EXPECT_LE(std::fabs(e.offset_v[std::size_t(c)] - truth),
              2 * e.offset_uncertainty_v[std::size_t(c)])
        << "channel " << c << ": " << e.offset_v[std::size_t(c)] - truth << " V against u "
        << e.offset_uncertainty_v[std::size_t(c)];
    // The 12-parameter model: off by about K1 K2 <f_c^2> = K1 K2 / 3, many of its own u.
    const MatrixFit& m = *r.matrix;
    const double k1 = sensor.channel[std::size_t(c)].sensitivity_v_per_g;
    const double k2 = sensor.channel[std::size_t(c)].k2_g_per_g2;
    EXPECT_NEAR(m.offset_v[std::size_t(c)] - truth, k1 * k2 / 3, 0.1 * std::fabs(k1 * k2 / 3));
    EXPECT_GT(std::fabs(m.offset_v[std::size_t(c)] - truth),
              5 * m.offset_uncertainty_v[std::size_t(c)]);
    // K2 per axis from the extended model.
    ASSERT_TRUE(e.k2_g_per_g2[std::size_t(c)]);
    EXPECT_NEAR(*e.k2_g_per_g2[std::size_t(c)], k2, 3 * *e.k2_uncertainty_g_per_g2[std::size_t(c)]);
  }
}

TEST(ModelCheck, NoiseFreeExtendedModelIsExactAndTheLinearOneBiasedByK1K2MeanOfFSquared) {
  const SensorModel sensor = k2_sensor();
  const auto positions = group_positions(three_plane_readings(sensor, 0, 1, 1));
  const MatrixFit e = fit_matrix_extended(positions);
  const MatrixFit m = fit_matrix(positions);
  for (int c = 0; c < 3; ++c) {
    const auto& ch = sensor.channel[std::size_t(c)];
    EXPECT_NEAR(e.offset_v[std::size_t(c)], ch.offset_v, 1e-6) << c;
    // <f_c^2> over the three planes: two of them turn axis c through gravity: 1/3.
    EXPECT_NEAR(m.offset_v[std::size_t(c)] - ch.offset_v,
                ch.sensitivity_v_per_g * ch.k2_g_per_g2 / 3.0, 2e-5)
        << c;
  }
  const Vector3 f = apply_matrix(e, sensor.noiseless_output_v(Vector3{0.6, -0.48, 0.64}));
  EXPECT_NEAR(f[0], 0.6, 1e-5);
  EXPECT_NEAR(f[1], -0.48, 1e-5);
  EXPECT_NEAR(f[2], 0.64, 1e-5);
}

TEST(ModelCheck, ALinearSensorIsNotRejectedAndThe12ParameterModelIsTrusted) {
  SensorModel sensor = paper_multisensor();
  const auto positions = group_positions(three_plane_readings(sensor, 50e-6, 5, 5));
  const CalibrationResult r = calibrate(positions, Method::all, lpu_only());
  ASSERT_TRUE(r.matrix_check);
  EXPECT_FALSE(r.matrix_check->lack_of_fit.rejected)
      << "p " << *r.matrix_check->lack_of_fit.p_value;
  EXPECT_EQ(r.trusted_three_axis_model, "matrix");
  for (const auto& axis : r.axes) {
    ASSERT_TRUE(axis && axis->tumble_check);
    EXPECT_FALSE(axis->tumble_check->lack_of_fit.rejected) << name_of(axis->axis);
    EXPECT_TRUE(axis->tumble_check->outliers.empty());
    EXPECT_NE(axis->tumble_check->lack_of_fit.basis.find("scatter"), std::string::npos);
  }
}

TEST(ModelCheck, A500MicrovoltOutlierOnZIsFlaggedAndKept) {
  const SensorModel sensor = paper_multisensor();
  std::vector<Reading> readings = three_plane_readings(sensor, 50e-6, 5, 6);
  // Position Z at 120 deg: all five readings 500 uV high on u_z.
  std::size_t hit = 0;
  for (Reading& r : readings)
    if (r.axis_under_test == Axis::z && r.angle_deg == 120.0) {
      *r.output[2] += 500e-6;
      ++hit;
    }
  ASSERT_EQ(hit, 5u);
  const auto positions = group_positions(readings);
  const CalibrationResult r = calibrate(positions, Method::all, lpu_only());
  const auto& z = *r.axes[2];
  EXPECT_EQ(z.tumble->positions, 36u) << "an outlier is never dropped";
  ASSERT_EQ(z.tumble_check->outliers.size(), 1u);
  const Outlier& o = z.tumble_check->outliers[0];
  EXPECT_EQ(o.channel, "u_z");
  EXPECT_NEAR(*o.angle_deg, 120.0, 1e-9);
  EXPECT_GT(o.residual_v, 4 * o.sigma_v);
  // The fit takes up its leverage (7 terms of 36): about 500 x (1 - 7/36) = 400 uV remain.
  EXPECT_NEAR(o.residual_v, 500e-6 * (1 - 7.0 / 36.0), 50e-6);
  EXPECT_EQ(positions[o.position].angle_deg, 120.0);
  // The matrix model sees it too, on u_z at that position.
  bool in_matrix = false;
  for (const Outlier& m : r.matrix_check->outliers)
    in_matrix = in_matrix || (m.channel == "u_z" && m.position == o.position);
  EXPECT_TRUE(in_matrix);
  for (const auto& axis : {r.axes[0], r.axes[1]}) EXPECT_TRUE(axis->tumble_check->outliers.empty());
}

TEST(ModelCheck, LackOfFitStatisticFollowsItsDefinition) {
  // Residuals 1, -1, 2 against sigma 1, 1, 2 with 2 dof: chi2 = 1 + 1 + 1 = 3, reduced 1.5;
  // against a spec (infinite dof) p = 1 - P(chi2_2 < 3) = exp(-1.5) = 0.2231.
  const std::vector<double> r{1, -1, 2};
  NoiseReference ref{{1, 1, 2}, infinite_dof, "spec"};
  const LackOfFit l = check_lack_of_fit(r, ref, 2);
  EXPECT_DOUBLE_EQ(l.statistic, 1.5);
  EXPECT_NEAR(*l.p_value, std::exp(-1.5), 1e-9);
  EXPECT_FALSE(l.rejected);
  ref.sigma_v = {0.1, 0.1, 0.2};  // chi2 = 300
  EXPECT_TRUE(check_lack_of_fit(r, ref, 2).rejected);
  ref.sigma_v = {0, 0, 0};
  EXPECT_FALSE(check_lack_of_fit(r, ref, 2).p_value);
}

}  // namespace
}  // namespace calbench::calibration
