// A sweep through the simulated bench (stage models + 34401A emulation + physics), then the
// calibration module: the configured sensor parameters come back within the noise.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>

#include "calbench/calibration/tumble.hpp"
#include "calbench/instruments/bench_config.hpp"
#include "calbench/simulator/sim_bench.hpp"

using namespace calbench;
using calibration::Axis;

namespace {

const std::string sim_bench = std::string(CALBENCH_SOURCE_DIR) + "/config/sim-bench.json";

std::vector<double> parse_readings(const std::string& reply) {
  std::vector<double> v;
  const char* p = reply.c_str();
  while (*p) {
    char* end = nullptr;
    v.push_back(std::strtod(p, &end));
    p = end;
    while (*p == ',' || *p == '\n' || *p == '\r') ++p;
  }
  return v;
}

}  // namespace

TEST(PhysicsCalibration, SweepThroughTheSimulatorRecoversTheSensor) {
  const instruments::BenchConfig config = instruments::load_bench_config(sim_bench);
  simulator::SimBench bench(config, 0.0, 7);
  auto& sweep = bench.stages()[0].model;
  auto& index = bench.stages()[1].model;
  ASSERT_EQ(sweep.home(0), simulator::StageAlarm::none);
  ASSERT_EQ(index.home(0), simulator::StageAlarm::none);
  for (auto& m : bench.meters()) {
    m.meter->receive("*RST;*CLS;CONF:VOLT:DC 10,3e-6;VOLT:NPLC 10;SAMP:COUN 5\n", 0);
    (void)m.meter->take_output(0);
  }
  const calibration::SensorModel& truth = config.simulation->sensor;

  // Each axis in turn: the index stage brings it into the sweep plane (x at 90, y and z at 0).
  for (Axis axis : calibration::all_axes) {
    const double index_deg = axis == Axis::x ? 90 : 0;
    ASSERT_EQ(index.move_to(0, std::llround(index_deg * 1000)), simulator::StageAlarm::none);
    std::vector<calibration::Reading> readings;
    for (int k = 0; k < 36; ++k) {
      const double sweep_deg = 10.0 * k;
      ASSERT_EQ(sweep.move_to(0, std::llround(sweep_deg * 1000)), simulator::StageAlarm::none);
      ASSERT_TRUE(sweep.in_position(0));
      auto& m = *bench.meters()[calibration::index_of(axis)].meter;
      m.receive("READ?\n", 0);
      const std::vector<double> samples = parse_readings(m.take_output(0));
      ASSERT_EQ(samples.size(), 5u);
      for (double s : samples) {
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
