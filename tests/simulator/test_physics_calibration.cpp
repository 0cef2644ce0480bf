// A sweep through the simulated bench (stage models + 34401A emulation + physics), then the
// calibration module: the configured sensor parameters come back within the noise, and a
// readings.csv as the daemon writes it passes (or fails) the lack-of-fit checks as it should.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <sstream>

#include "calbench/calibration/calibrate.hpp"
#include "calbench/calibration/readings_csv.hpp"
#include "calbench/calibration/tumble.hpp"
#include "calbench/instruments/bench_config.hpp"
#include "calbench/simulator/sim_bench.hpp"
#include "meter_reply.hpp"

using namespace calbench;
using calibration::Axis;

namespace {

const std::string sim_bench = std::string(CALBENCH_SOURCE_DIR) + "/config/sim-bench.json";

// The bench homed, every meter at NPLC 10 (the paper's setting) taking 5 samples per READ?.
void prepare(simulator::SimBench& bench) {
  ASSERT_EQ(bench.stages()[0].model.home(0), simulator::StageAlarm::none);
  ASSERT_EQ(bench.stages()[1].model.home(0), simulator::StageAlarm::none);
  for (auto& m : bench.meters()) {
    m.meter->receive("*RST;*CLS;CONF:VOLT:DC 10,3e-6;VOLT:NPLC 10;SAMP:COUN 5\n", 0);
    (void)m.meter->take_output(0);
  }
}

// The stages to (sweep, index), then one READ? of the meter of channel c: its 5 samples.
std::vector<double> samples_at(simulator::SimBench& bench, double sweep_deg, double index_deg,
                               Axis c) {
  auto& sweep = bench.stages()[0].model;
  auto& index = bench.stages()[1].model;
  EXPECT_EQ(index.move_to(0, std::llround(index_deg * 1000)), simulator::StageAlarm::none);
  EXPECT_EQ(sweep.move_to(0, std::llround(sweep_deg * 1000)), simulator::StageAlarm::none);
  EXPECT_TRUE(sweep.in_position(0));
  auto& m = *bench.meters()[std::size_t(calibration::index_of(c))].meter;
  m.receive("READ?\n", 0);
  std::vector<double> samples = parse_readings(m.take_output(0));
  EXPECT_EQ(samples.size(), 5u);
  return samples;
}

// Where the index stage puts each axis in the sweep plane (sequences/paper-3axis.json): X at
// 90 deg, Y at 0, Z at 45 (so that the three tumbles lie in three planes).
double paper_index_deg(Axis axis) { return axis == Axis::x ? 90 : axis == Axis::y ? 0 : 45; }

}  // namespace

TEST(PhysicsCalibration, SweepThroughTheSimulatorRecoversTheSensor) {
  const instruments::BenchConfig config = instruments::load_bench_config(sim_bench);
  simulator::SimBench bench(config, 0.0, 7);
  prepare(bench);
  const calibration::SensorModel& truth = config.simulation->sensor;

  // Each axis in turn: the index stage brings it into the sweep plane (x at 90, y and z at 0).
  for (Axis axis : calibration::all_axes) {
    const double index_deg = axis == Axis::x ? 90 : 0;
    std::vector<calibration::Reading> readings;
    for (int k = 0; k < 36; ++k) {
      const double sweep_deg = 10.0 * k;
      for (double s : samples_at(bench, sweep_deg, index_deg, axis)) {
        calibration::Reading r;
        r.axis_under_test = axis;
        r.specific_force_g = config.specific_force_g(sweep_deg, index_deg);
        r.output[calibration::index_of(axis)] = s;
        readings.push_back(r);
      }
    }
    const auto positions = calibration::group_positions(readings);
    ASSERT_EQ(positions.size(), 36u);
    const calibration::TumbleFit fit = calibration::fit_tumble(positions, axis);
    const calibration::ChannelModel& c = truth.channel[calibration::index_of(axis)];
    SCOPED_TRACE(std::string("axis ") + calibration::name_of(axis));
    // The sensed scale factor is K1 times the norm of the sensing direction within the plane;
    // the directions here are within 0.0025 rad of the axes, i.e. a few ppm.
    const double tol_k1 = 5 * fit.uncertainty.scale_factor_v_per_g + 1e-5;
    EXPECT_NEAR(fit.scale_factor_v_per_g, c.sensitivity_v_per_g, tol_k1);
    EXPECT_NEAR(fit.bias_v, c.offset_v, 5 * fit.uncertainty.bias_v + 1e-5);
    ASSERT_TRUE(fit.k2_g_per_g2);
    EXPECT_NEAR(*fit.k2_g_per_g2, c.k2_g_per_g2,
                5 * fit.uncertainty.k2_g_per_g2.value_or(1) + 1e-5);
    // The noise of a position mean is the configured density over the meter's bandwidth.
    const double sigma_reading = truth.reading_noise_v(axis, 0.2);
    EXPECT_NEAR(fit.residual_rms_v, sigma_reading / std::sqrt(5.0), 0.5 * sigma_reading);
    EXPECT_LT(fit.uncertainty.scale_factor_v_per_g, 1e-4);
  }
}

namespace {

std::string number(double v) {
  char buffer[40];
  std::snprintf(buffer, sizeof buffer, "%.12g", v);
  return buffer;
}

// The paper's three-axis campaign on the simulated bench, all three meters read at every
// position, written as the daemon writes readings.csv (daemon/engine/run_files.cpp): one row
// per position, the mean of its 5 samples per channel, their standard deviation and count.
// angle_deg is left empty: the fits take a_i, a_p from f_x_g, f_y_g, f_z_g.
std::string daemon_readings_csv(const instruments::BenchConfig& config, std::uint64_t seed) {
  simulator::SimBench bench(config, 0.0, seed);
  prepare(bench);
  std::string csv =
      "step,position,axis,angle_deg,sweep_deg,index_deg,u_x,u_y,u_z,u_x_sd_v,u_y_sd_v,u_z_sd_v,"
      "samples,f_x_g,f_y_g,f_z_g,time_s\n";
  std::size_t position = 0;
  for (Axis axis : calibration::all_axes) {
    const double index_deg = paper_index_deg(axis);
    for (int k = 0; k < 36; ++k, ++position) {
      const double sweep_deg = 10.0 * k;
      std::string means, sds;
      for (Axis c : calibration::all_axes) {
        const std::vector<double> v = samples_at(bench, sweep_deg, index_deg, c);
        double m = 0, ss = 0;
        for (double x : v) m += x / double(v.size());
        for (double x : v) ss += (x - m) * (x - m);
        means += number(m) + ",";
        sds += number(std::sqrt(ss / double(v.size() - 1))) + ",";
      }
      const calibration::Vector3 f = config.specific_force_g(sweep_deg, index_deg);
      csv += std::to_string(2 * calibration::index_of(axis) + 2) + "," + std::to_string(position) +
             "," + calibration::name_of(axis) + ",," + number(sweep_deg) + "," + number(index_deg) +
             "," + means + sds + "5," + number(f[0]) + "," + number(f[1]) + "," + number(f[2]) +
             "," + number(double(position)) + "\n";
    }
  }
  return csv;
}

calibration::CalibrationResult calibrate_csv(const std::string& csv) {
  std::istringstream in(csv);
  calibration::CalibrationOptions options;
  options.monte_carlo.trials = 0;
  return calibration::calibrate(
      calibration::group_positions(calibration::parse_readings_csv(in, "readings.csv")),
      calibration::Method::all, options);
}

}  // namespace

// Issue 11: every model of every daemon run read "rejected" because the reader dropped the
// rows' standard deviations and counts. A linear sensor (K2 = 0) must pass both the tumble
// fit's and the 12-parameter model's checks at a reduced chi-square near 1.
TEST(PhysicsCalibration, DaemonReadingsCsvOfALinearSensorFitsWithinTheNoise) {
  instruments::BenchConfig config = instruments::load_bench_config(sim_bench);
  for (auto& c : config.simulation->sensor.channel) c.k2_g_per_g2 = 0;
  const calibration::CalibrationResult r = calibrate_csv(daemon_readings_csv(config, 11));
  for (const auto& axis : r.axes) {
    ASSERT_TRUE(axis && axis->tumble_check);
    const calibration::LackOfFit& l = axis->tumble_check->lack_of_fit;
    std::printf("tumble %c: reduced chi-square %.3f (dof %g, reference dof %g), p %.3f\n",
                calibration::name_of(axis->axis), l.statistic, l.dof, l.reference_dof,
                l.p_value.value_or(NAN));
    EXPECT_EQ(axis->readings, 180u) << "36 positions of 5 samples";
    EXPECT_EQ(l.reference_dof, 144.0);
    EXPECT_NE(l.basis.find("scatter within positions"), std::string::npos) << l.basis;
    EXPECT_FALSE(l.rejected) << calibration::name_of(axis->axis) << ": " << l.statistic;
    EXPECT_GT(l.statistic, 0.4);
    EXPECT_LT(l.statistic, 1.8);
    EXPECT_TRUE(axis->tumble_check->outliers.empty());
  }
  ASSERT_TRUE(r.matrix_check);
  const calibration::LackOfFit& m = r.matrix_check->lack_of_fit;
  std::printf("matrix: reduced chi-square %.3f (dof %g), p %.3f\n", m.statistic, m.dof,
              m.p_value.value_or(NAN));
  EXPECT_FALSE(m.rejected) << m.statistic;
  EXPECT_GT(m.statistic, 0.6);
  EXPECT_LT(m.statistic, 1.4);
  EXPECT_EQ(r.trusted_three_axis_model, "matrix");
}

// The same campaign with the configured K2 (0.002 / -0.0015 / 0.001): the tumble fit models K2
// and passes, the 12-parameter model does not and is rejected, the extended one is trusted.
TEST(PhysicsCalibration, DaemonReadingsCsvOfASensorWithK2RejectsThe12ParameterModel) {
  const instruments::BenchConfig config = instruments::load_bench_config(sim_bench);
  ASSERT_NE(config.simulation->sensor.channel[0].k2_g_per_g2, 0.0);
  const calibration::CalibrationResult r = calibrate_csv(daemon_readings_csv(config, 11));
  for (const auto& axis : r.axes) {
    ASSERT_TRUE(axis && axis->tumble_check);
    EXPECT_FALSE(axis->tumble_check->lack_of_fit.rejected)
        << calibration::name_of(axis->axis) << ": " << axis->tumble_check->lack_of_fit.statistic;
  }
  ASSERT_TRUE(r.matrix_check && r.matrix_extended_check);
  std::printf("matrix: reduced chi-square %.1f, extended %.3f\n",
              r.matrix_check->lack_of_fit.statistic,
              r.matrix_extended_check->lack_of_fit.statistic);
  EXPECT_TRUE(r.matrix_check->lack_of_fit.rejected);
  EXPECT_GT(r.matrix_check->lack_of_fit.statistic, 10.0);
  EXPECT_FALSE(r.matrix_extended_check->lack_of_fit.rejected);
  EXPECT_EQ(r.trusted_three_axis_model, "matrix_extended");
}
