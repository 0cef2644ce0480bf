// Issue 8: the tumble angle follows one convention everywhere. Every sweep of every shipped
// sequence, on every shipped bench config, is planned, "measured" from the bench kinematics at
// the planned stage angles, written to readings.csv as the engine does and calibrated as the
// engine does: the angle must grow towards the pendulous direction the fit reports, and the
// residuals must carry the readings' own angles.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <filesystem>
#include <numbers>
#include <sstream>

#include "calbench/calibration/kinematics.hpp"
#include "calbench/calibration/readings_csv.hpp"
#include "calbench/calibration/sensor_model.hpp"
#include "calbench/calibration/tumble.hpp"
#include "calbench/instruments/bench_config.hpp"
#include "calbench/sequences/sequence.hpp"
#include "engine/plan.hpp"
#include "engine/run_files.hpp"

namespace calbench::daemon {
namespace {

namespace fs = std::filesystem;
using calibration::Axis;
using nlohmann::json;

const std::string source = CALBENCH_SOURCE_DIR;

double radians(double deg) { return deg * std::numbers::pi / 180.0; }

std::vector<fs::path> files_in(const std::string& dir, const std::string& suffix) {
  std::vector<fs::path> out;
  for (const auto& e : fs::directory_iterator(source + "/" + dir)) {
    const std::string name = e.path().filename().string();
    if (name.size() > suffix.size() && name.ends_with(suffix) && name.find("schema") == name.npos)
      out.push_back(e.path());
  }
  std::sort(out.begin(), out.end());
  return out;
}

// The journal's reading records for a plan, measured exactly at the commanded angles by the
// simulator's default sensor with some misalignment (noise-free).
std::vector<records::Reading> simulated_records(const Plan& plan,
                                                const instruments::BenchConfig& bench) {
  calibration::SensorModel sensor = calibration::paper_multisensor();
  sensor.axis_direction = {{{1.0, 0.003, -0.002}, {-0.001, 1.0, 0.0025}, {0.002, -0.0015, 1.0}}};
  sensor.channel[0].k2_g_per_g2 = 0.002;
  std::vector<records::Reading> readings;
  for (const PlannedPosition& p : plan.positions) {
    const double sweep = p.stage_deg.at(0).deg;
    const double index = p.stage_deg.size() > 1 ? p.stage_deg[1].deg : 0.0;
    const auto f = bench.specific_force_g(sweep, index);
    records::Reading r;
    r.step = p.step;
    r.position = p.index;
    r.axis = p.axis();
    r.angle_deg = p.angle_deg();
    r.dwell = p.dwell;
    r.commanded_deg = r.measured_deg = {sweep, index};
    r.f_g = f;
    for (Axis c : p.channels)
      r.channels[std::size_t(calibration::index_of(c))] =
          records::ChannelSamples{"dmm", {sensor.noiseless_output_v(c, f)}, 0};
    r.time_s = double(p.index);
    readings.push_back(r);
  }
  return readings;
}

TEST(TumbleConvention, EverySweepOfEveryShippedSequenceGrowsTowardsTheReportedPendulousAxis) {
  int sweeps_checked = 0;
  for (const fs::path& bench_file : files_in("config", ".json")) {
    const auto bench = instruments::load_bench_config(bench_file);
    for (const fs::path& sequence_file : files_in("sequences", ".json")) {
      SCOPED_TRACE(bench_file.filename().string() + " + " + sequence_file.filename().string());
      const auto sequence = sequences::load_sequence(sequence_file, bench);
      const Plan plan = make_plan(sequence, bench);
      const std::string csv = readings_csv_text(simulated_records(plan, bench));
      const auto calibration = calibrate_readings_csv(csv);
      if (plan.sweeps.empty()) continue;
      ASSERT_TRUE(calibration);

      // The readings' angles as readings.csv has them, by axis.
      std::istringstream in(csv);
      const auto readings = calibration::parse_readings_csv(in, "readings.csv");
      for (const auto& [first, last] : plan.sweeps) {
        const PlannedPosition& p0 = plan.positions[first];
        const Axis axis = *p0.axis();
        const std::string name(1, calibration::name_of(axis));
        SCOPED_TRACE("sweep of axis " + name);
        const json& t = calibration->at("axes").at(name).at("tumble");
        ASSERT_TRUE(t.at("pendulous_direction").is_array());
        const calibration::Vector3 d = t.at("pendulous_direction").get<calibration::Vector3>();
        // The reported direction is the canonical one (the plan turned the stage to match).
        const calibration::Vector3 canonical = calibration::canonical_pendulous_direction(axis, d);
        for (int c = 0; c < 3; ++c) EXPECT_NEAR(d[std::size_t(c)], canonical[std::size_t(c)], 1e-9);

        // At tumble angle 10 deg the force along the pendulous direction is +sin(10 deg) and
        // along the input axis cos(10 deg): the stage angles of the sweep's own index position.
        const double sweep0 =
            *sweep_zero_deg(bench, axis, p0.stage_deg.size() > 1 ? p0.stage_deg[1].deg : 0.0);
        const double index = p0.stage_deg.size() > 1 ? p0.stage_deg[1].deg : 0.0;
        const double turn = tumble_direction(bench, axis, index, sweep0);
        const auto f10 = bench.specific_force_g(sweep0 + turn * 10.0, index);
        EXPECT_NEAR(f10[0] * d[0] + f10[1] * d[1] + f10[2] * d[2], std::sin(radians(10)), 1e-9);
        EXPECT_NEAR(f10[std::size_t(calibration::index_of(axis))], std::cos(radians(10)), 1e-9);
        // And every planned position of the sweep: f along d is sin(angle), as in readings.csv.
        for (std::size_t k = first; k <= last; ++k) {
          const PlannedPosition& p = plan.positions[k];
          const auto f = bench.specific_force_g(p.stage_deg[0].deg, index);
          EXPECT_NEAR(f[0] * d[0] + f[1] * d[1] + f[2] * d[2], std::sin(radians(*p.angle_deg())),
                      1e-9)
              << "position " << k << " at " << *p.angle_deg() << " deg";
        }

        // The residuals carry the readings' angles, in the readings' order (an angle measured
        // again, as a remounting sequence does, is one position: its first reading's place).
        std::vector<double> reading_angles;
        for (const auto& r : readings)
          if (r.axis_under_test == axis && std::find(reading_angles.begin(), reading_angles.end(),
                                                     *r.angle_deg) == reading_angles.end())
            reading_angles.push_back(*r.angle_deg);
        const json& residuals = t.at("residuals");
        ASSERT_EQ(residuals.size(), reading_angles.size());
        for (std::size_t k = 0; k < residuals.size(); ++k)
          EXPECT_NEAR(residuals[k].at("angle_deg").get<double>(), reading_angles[k], 1e-6)
              << "residual " << k;
        ++sweeps_checked;
      }
    }
  }
  // 2 bench configs x (3 sweeps of paper-3axis + 3 of quick-check).
  EXPECT_GE(sweeps_checked, 12);
}

TEST(TumbleConvention,
     ReadingsWrittenWithTheOppositeAngleGetTheNegativeDirectionNotMirroredAngles) {
  // A readings file whose angle grows towards -Z (as calbench wrote before this fix): the fit
  // follows the file's angles and says so in the direction, so the report is not mirrored.
  std::vector<calibration::Reading> readings;
  for (int k = 0; k < 36; ++k) {
    const double a = 10.0 * k;
    calibration::Reading r;
    r.axis_under_test = Axis::x;
    r.angle_deg = a;
    r.specific_force_g = calibration::Vector3{std::cos(radians(a)), 0, -std::sin(radians(a))};
    r.output[0] = 8.58 + 1.58 * (std::cos(radians(a)) + 0.003 * -std::sin(radians(a)));
    readings.push_back(r);
  }
  const auto fit =
      calibration::fit_tumble(calibration::group_positions(readings), Axis::x, {.harmonics = 3});
  ASSERT_TRUE(fit.pendulous_direction);
  EXPECT_NEAR((*fit.pendulous_direction)[2], -1.0, 1e-12);
  // The output has 0.003 f_z: towards the pendulous direction -Z that is d_p = -0.003.
  EXPECT_NEAR(*fit.misalignment_p_rad, -0.003, 1e-9);
  for (int k = 0; k < 36; ++k) EXPECT_NEAR(fit.angle_deg[std::size_t(k)], 10.0 * k, 1e-9);
}

}  // namespace
}  // namespace calbench::daemon
