// The shipped sequences parse against both shipped benches, and say what their files say.
#include <gtest/gtest.h>

#include <algorithm>
#include <fstream>
#include <nlohmann/json.hpp>

#include "test_support.hpp"

namespace calbench::sequences::test {
namespace {

using calibration::Axis;

const std::vector<Axis> xyz{Axis::x, Axis::y, Axis::z};

class ShippedSequence : public ::testing::TestWithParam<const char*> {};

TEST_P(ShippedSequence, ValidatesAgainstBothBenches) {
  const std::filesystem::path file = source_dir() / "sequences" / GetParam();
  for (const instruments::BenchConfig* bench : {&sim_bench(), &example_bench()}) {
    try {
      const Sequence s = load_sequence(file, *bench);
      EXPECT_EQ(s.source, file.string());
      EXPECT_FALSE(s.json_text.empty());
      EXPECT_EQ(nlohmann::json::parse(s.json_text)["name"], s.name);
    } catch (const SequenceError& e) {
      ADD_FAILURE() << bench->source << ":\n" << e.what();
    }
  }
}

INSTANTIATE_TEST_SUITE_P(All, ShippedSequence,
                         ::testing::Values("paper-3axis.json", "quick-check.json",
                                           "noise-dwell.json", "multisensor-noise.json",
                                           "remount-3axis.json"));

TEST(ShippedSequences, Paper3AxisSaysWhatTheFileSays) {
  const Sequence s = load_sequence(source_dir() / "sequences/paper-3axis.json", sim_bench());
  EXPECT_EQ(s.name, "paper-3axis");
  EXPECT_EQ(s.metadata.operator_name, "unattended");
  EXPECT_EQ(s.metadata.sensor_serial, "paper-multisensor");
  EXPECT_NE(s.metadata.notes.find("index stage"), std::string::npos);
  ASSERT_TRUE(s.meter.range_v.has_value());
  EXPECT_EQ(*s.meter.range_v, 10);
  EXPECT_FALSE(s.meter.resolution_v.has_value());
  EXPECT_EQ(s.meter.nplc, 10);
  EXPECT_EQ(s.meter.samples_per_position, 5);
  EXPECT_EQ(s.meter.autozero, Autozero::on);
  EXPECT_FALSE(s.meter.trigger_delay_s.has_value());
  EXPECT_FALSE(s.motion.speed_deg_per_s.has_value());

  ASSERT_EQ(s.steps.size(), 8u);
  std::vector<std::string> types;
  for (const Step& step : s.steps) types.emplace_back(name_of(step));
  EXPECT_EQ(types, (std::vector<std::string>{"home", "move", "sweep", "move", "sweep", "move",
                                             "sweep", "park"}));
  EXPECT_EQ(std::get<HomeStep>(s.steps[0]).stages, (std::vector<std::string>{"sweep", "index"}));
  const auto& to_x = std::get<MoveStep>(s.steps[1]);
  EXPECT_EQ(to_x.stage, "index");
  EXPECT_EQ(to_x.position_deg, 90);
  EXPECT_EQ(std::get<MoveStep>(s.steps[3]).position_deg, 0);
  EXPECT_EQ(std::get<MoveStep>(s.steps[5]).position_deg, 45);  // Z in a third plane
  const Axis axes[] = {Axis::x, Axis::y, Axis::z};
  const std::size_t sweeps[] = {2, 4, 6};
  for (int i = 0; i < 3; ++i) {
    const auto& sweep = std::get<SweepStep>(s.steps[sweeps[i]]);
    EXPECT_EQ(sweep.stage, "sweep");
    EXPECT_EQ(sweep.axis, axes[i]);
    EXPECT_EQ(sweep.start_deg, 0);
    EXPECT_EQ(sweep.step_deg, 10);
    EXPECT_EQ(sweep.count, 36);
    EXPECT_EQ(sweep.direction, +1);
    EXPECT_EQ(sweep.channels, xyz);
    EXPECT_EQ(sweep.angle_deg(35), 350);
  }
  const auto& park = std::get<ParkStep>(s.steps[7]);
  EXPECT_EQ(park.positions_deg,
            (std::vector<std::pair<std::string, double>>{{"sweep", 0}, {"index", 0}}));
  EXPECT_EQ(s.position_count(), 108);
}

// The index positions of the paper sequence put the axis under test in the sweep plane, by the
// bench's own kinematics: turning the sweep stage through a full turn, that axis reads from
// +1 g down to -1 g.
TEST(ShippedSequences, Paper3AxisIndexPositionsBringEachAxisIntoTheSweepPlane) {
  const Sequence s = load_sequence(source_dir() / "sequences/paper-3axis.json", sim_bench());
  double index_deg = 0;
  int sweeps = 0;
  for (const Step& step : s.steps) {
    if (const auto* move = std::get_if<MoveStep>(&step); move && move->stage == "index")
      index_deg = move->position_deg;
    const auto* sweep = std::get_if<SweepStep>(&step);
    if (!sweep) continue;
    ++sweeps;
    double low_g = 2, high_g = -2;
    for (int sweep_deg = 0; sweep_deg < 360; ++sweep_deg) {
      const double f = sim_bench().specific_force_g(sweep_deg, index_deg)[index_of(sweep->axis)];
      low_g = std::min(low_g, f);
      high_g = std::max(high_g, f);
    }
    EXPECT_NEAR(high_g, 1, 1e-9) << "axis " << calibration::name_of(sweep->axis);
    EXPECT_NEAR(low_g, -1, 1e-9) << "axis " << calibration::name_of(sweep->axis);
  }
  EXPECT_EQ(sweeps, 3);
}

TEST(ShippedSequences, QuickCheckSaysWhatTheFileSays) {
  const Sequence s = load_sequence(source_dir() / "sequences/quick-check.json", example_bench());
  EXPECT_EQ(s.name, "quick-check");
  EXPECT_EQ(s.meter.nplc, 1);
  EXPECT_EQ(s.meter.samples_per_position, 3);
  ASSERT_EQ(s.steps.size(), 7u);
  // Omitted stages and positions: every stage of the bench, in its order.
  EXPECT_EQ(std::get<HomeStep>(s.steps[0]).stages, (std::vector<std::string>{"sweep", "index"}));
  for (const std::size_t i : {2u, 4u, 5u}) {
    const auto& sweep = std::get<SweepStep>(s.steps[i]);
    EXPECT_EQ(sweep.count, 6);
    EXPECT_EQ(sweep.step_deg, 60);
    EXPECT_EQ(sweep.channels, xyz);  // omitted: all three
  }
  EXPECT_EQ(std::get<ParkStep>(s.steps[6]).positions_deg,
            (std::vector<std::pair<std::string, double>>{{"sweep", 0}, {"index", 0}}));
  EXPECT_EQ(s.position_count(), 18);
}

TEST(ShippedSequences, NoiseDwellSaysWhatTheFileSays) {
  const Sequence s = load_sequence(source_dir() / "sequences/noise-dwell.json", sim_bench());
  EXPECT_EQ(s.name, "noise-dwell");
  EXPECT_EQ(s.meter.nplc, 10);
  ASSERT_EQ(s.steps.size(), 5u);
  const auto& dwell = std::get<DwellStep>(s.steps[3]);
  EXPECT_EQ(dwell.readings, 200);
  EXPECT_EQ(dwell.channels, xyz);
  EXPECT_EQ(dwell.label, "noise at Z up");
  // Z up at the dwell: sweep 0, index 0.
  EXPECT_EQ(std::get<MoveStep>(s.steps[1]).position_deg, 0);
  EXPECT_EQ(std::get<MoveStep>(s.steps[2]).position_deg, 0);
  const calibration::Vector3 f = sim_bench().specific_force_g(0, 0);
  EXPECT_NEAR(f[2], 1, 1e-12);
}

TEST(ShippedSequences, ExampleBenchIsARealSerialBench) {
  const instruments::BenchConfig& b = example_bench();
  EXPECT_FALSE(b.time_scale.has_value());
  EXPECT_FALSE(b.simulation.has_value());
  ASSERT_EQ(b.stages.size(), 2u);
  EXPECT_EQ(b.stages[0].endpoint.rfind("modbus-rtu:///dev/ttyUSB0", 0), 0u);
  EXPECT_NE(b.stages[0].endpoint.find("unit=1"), std::string::npos);
  EXPECT_NE(b.stages[1].endpoint.find("unit=2"), std::string::npos);
  ASSERT_EQ(b.meters.size(), 3u);
  for (const instruments::MeterConfig& m : b.meters) {
    EXPECT_EQ(m.endpoint.rfind("serial:///dev/ttyS", 0), 0u) << m.endpoint;
    EXPECT_NE(m.endpoint.find("baud=9600&data=8&parity=none&stop=2"), std::string::npos);
  }
}

TEST(Schema, IsEmbeddedAndIsTheSourceFile) {
  std::ifstream in(source_dir() / "sequences/sequence.schema.json");
  const std::string file((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  EXPECT_EQ(sequence_schema_text(), file);
  const nlohmann::json schema = nlohmann::json::parse(sequence_schema_text());
  EXPECT_EQ(schema["title"], "calbench.sequence/1");
}

}  // namespace
}  // namespace calbench::sequences::test
