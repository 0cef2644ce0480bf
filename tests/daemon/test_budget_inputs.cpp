// A run's budget is computed with the bench's declared Type B inputs and the range and NPLC its
// sequence measured with, the same way by the engine (bench config + sequence) and from run.json
// (the report, `calbench calibrate --run`).
#include <gtest/gtest.h>

#include <cmath>
#include <fstream>
#include <sstream>

#include "calbench/base/files.hpp"
#include "engine/budget_inputs.hpp"
#include "engine/run_files.hpp"

namespace calbench::daemon {
namespace {

using nlohmann::json;

const std::string source_dir = CALBENCH_SOURCE_DIR;

std::string slurp(const std::string& path) { return base::read_file(path).value_or(""); }

json bench_with_inputs() {
  json doc = json::parse(slurp(source_dir + "/config/sim-bench.json"));
  doc["uncertainty_inputs"] = {
      {"meter", {{"interval", "24h"}}},
      {"gravity", {{"value_m_s2", 9.80891}, {"u_m_s2", 2e-5}, {"source", "survey point B12"}}}};
  return doc;
}

const json* contribution(const json& budget, const std::string& starts_with) {
  for (const json& c : budget.at("contributions"))
    if (c.at("source").get<std::string>().rfind(starts_with, 0) == 0) return &c;
  return nullptr;
}

TEST(BudgetInputs, TheSequencesRangeAndNplcAndTheBenchsInputsReachTheBudget) {
  const json doc = bench_with_inputs();
  const auto bench = instruments::parse_bench_config(doc.dump(), "bench.json");
  sequences::MeterSettings meter;
  meter.range_v = 10;
  meter.nplc = 1;
  auto options = calibration_options_for(bench, meter);
  EXPECT_DOUBLE_EQ(options.type_b.meter_range_v, 10);
  EXPECT_DOUBLE_EQ(options.type_b.meter_nplc, 1);
  EXPECT_FALSE(options.type_b.meter_autorange);  // a fixed range: one gain and offset
  EXPECT_EQ(options.type_b.meter_interval, calibration::SpecInterval::hours_24);
  options.monte_carlo.trials = 0;  // the law of propagation is what is checked here

  const std::string csv = slurp(source_dir + "/calibration/data/paper-example.csv");
  const auto cal = calibrate_readings_csv(csv, options);
  ASSERT_TRUE(cal);
  const json& b = (*cal)["axes"]["X"]["tumble"]["uncertainty_budget"];
  // 34401A, 10 V range, 24 hours: 0.0015 % of reading + 0.0004 % of range, rectangular.
  const json* gain = contribution(b["bias_v"], "meter gain");
  const json* offset = contribution(b["bias_v"], "meter offset");
  ASSERT_TRUE(gain && offset);
  EXPECT_NEAR((*gain)["value"].get<double>(), 0.0015e-2 / std::sqrt(3.0), 1e-12);
  EXPECT_NEAR((*offset)["value"].get<double>(), 0.0004e-2 * 10 / std::sqrt(3.0), 1e-12);
  EXPECT_NE((*offset)["source"].get<std::string>().find("24h"), std::string::npos);
  // NPLC 1: the noise adder 0.001 % of range + 20 uV, and the resolution 3e-6 of range.
  const json* adder = contribution(b["bias_v"], "meter noise adder at NPLC 1");
  ASSERT_TRUE(adder) << b["bias_v"].dump(1);
  EXPECT_NEAR((*adder)["value"].get<double>(), (0.001e-2 * 10 + 20e-6) / std::sqrt(3.0), 1e-12);
  const json* resolution = contribution(b["bias_v"], "meter resolution");
  ASSERT_TRUE(resolution);
  EXPECT_NE((*resolution)["source"].get<std::string>().find("3e-05 V"), std::string::npos)
      << (*resolution)["source"];
  // V/(m/s^2) in the declared local gravity, with its uncertainty and source.
  const json& si = b["scale_factor_v_per_m_s2"];
  EXPECT_NEAR(si["value"].get<double>(),
              (*cal)["axes"]["X"]["tumble"]["scale_factor_v_per_g"].get<double>() / 9.80891, 1e-12);
  const json* g = contribution(si, "local gravity 9.80891");
  ASSERT_TRUE(g);
  EXPECT_DOUBLE_EQ((*g)["value"].get<double>(), 2e-5);
  EXPECT_NE((*g)["source"].get<std::string>().find("survey point B12"), std::string::npos);
  EXPECT_DOUBLE_EQ(b["local_gravity_m_s2"].get<double>(), 9.80891);

  // The defaults (10 V, 1 year, NPLC 10) have no noise adder: the run's own settings count.
  auto defaults = calibration::CalibrationOptions{};
  defaults.monte_carlo.trials = 0;
  const auto plain = calibrate_readings_csv(csv, defaults);
  ASSERT_TRUE(plain);
  EXPECT_FALSE(contribution((*plain)["axes"]["X"]["tumble"]["uncertainty_budget"]["bias_v"],
                            "meter noise adder"));
}

TEST(BudgetInputs, RunJsonGivesTheSameInputsAndAutorangeFollowsTheData) {
  const json doc = bench_with_inputs();
  const auto bench = instruments::parse_bench_config(doc.dump(), "bench.json");
  sequences::MeterSettings meter;  // range_v absent: autorange
  meter.nplc = 0.2;
  const auto from_bench = calibration_options_for(bench, meter);
  const json run{
      {"bench", doc},
      {"sequence", {{"meter", {{"range_v", "auto"}, {"nplc", 0.2}, {"autozero", "off"}}}}}};
  const auto from_run = calibration_options_for_run(run);
  EXPECT_DOUBLE_EQ(from_bench.type_b.meter_range_v, 0);  // resolved on the data
  EXPECT_DOUBLE_EQ(from_run.type_b.meter_range_v, 0);
  // Issue 23: an autoranged run's budgets give each range its own gain and offset.
  EXPECT_TRUE(from_bench.type_b.meter_autorange);
  EXPECT_TRUE(from_run.type_b.meter_autorange);
  EXPECT_DOUBLE_EQ(from_run.type_b.meter_nplc, 0.2);
  EXPECT_FALSE(from_run.type_b.meter_autozero);
  EXPECT_EQ(from_run.type_b.meter_interval, calibration::SpecInterval::hours_24);
  EXPECT_DOUBLE_EQ(from_run.type_b.local_gravity_m_s2, 9.80891);
  EXPECT_EQ(from_run.type_b.gravity_source, from_bench.type_b.gravity_source);

  EXPECT_DOUBLE_EQ(autorange_v(8.6), 10);
  EXPECT_DOUBLE_EQ(autorange_v(11.9), 10);  // 20 % overrange
  EXPECT_DOUBLE_EQ(autorange_v(12.1), 100);
  EXPECT_DOUBLE_EQ(autorange_v(0.05), 0.1);
  EXPECT_DOUBLE_EQ(autorange_v(2000), 1000);
  calibration::Position p;
  p.channel[0] = {5, 10.31, 1e-4};
  calibration::TypeBInputs t = from_run.type_b;
  resolve_autorange(t, std::span<const calibration::Position>(&p, 1));
  EXPECT_DOUBLE_EQ(t.meter_range_v, 10);

  // A run.json whose bench cannot be read (older, or edited) falls back to the defaults.
  const auto old = calibration_options_for_run(json{{"bench", {{"schema", "nonsense"}}}});
  EXPECT_DOUBLE_EQ(old.type_b.local_gravity_m_s2, calibration::standard_gravity_m_s2);
}

// Issue 26 item 1: a run.json whose members are not what run.json holds is refused with the
// file and the JSON pointer (calbench calibrate --run aborted on a null sequence).
TEST(BudgetInputs, AMalformedRunJsonIsRefusedWithTheFileAndThePointer) {
  const auto refused = [](const json& run) -> std::string {
    try {
      calibration_options_for_run(run, "r.json");
    } catch (const RunJsonError& e) {
      EXPECT_EQ(std::string(e.what()).rfind("r.json: ", 0), 0u) << e.what();
      EXPECT_NE(std::string(e.what()).find(e.pointer() + " is not"), std::string::npos) << e.what();
      return e.pointer();
    }
    return "accepted";
  };
  for (const json& bad : {json(nullptr), json(1), json("s"), json::array({1})}) {
    EXPECT_EQ(refused({{"sequence", bad}}), "/sequence") << bad;
    EXPECT_EQ(refused({{"sequence", {{"meter", bad}}}}), "/sequence/meter") << bad;
  }
  EXPECT_EQ(refused(json::array()), "");
  EXPECT_EQ(refused({{"bench", 3}}), "/bench");
  EXPECT_EQ(refused({{"sequence", {{"meter", {{"nplc", "10"}}}}}}), "/sequence/meter/nplc");
  EXPECT_EQ(refused({{"sequence", {{"meter", {{"range_v", "10 V"}}}}}}), "/sequence/meter/range_v");
  EXPECT_EQ(refused({{"sequence", {{"meter", {{"range_v", nullptr}}}}}}),
            "/sequence/meter/range_v");
  EXPECT_EQ(refused({{"sequence", {{"meter", {{"autozero", false}}}}}}),
            "/sequence/meter/autozero");
  // Read through records::RunInfo: any of run.json's keys of another type is refused too.
  EXPECT_EQ(refused({{"state", 5}}), "/state");
  EXPECT_EQ(refused({{"total_positions", "many"}}), "/total_positions");
  EXPECT_EQ(refused({{"instruments", {{"dmm-x", 1}}}}), "/instruments/dmm-x");
  try {
    calibration_options_for_run(json{{"sequence", nullptr}});
    ADD_FAILURE();
  } catch (const RunJsonError& e) {
    EXPECT_STREQ(e.what(), "run.json: /sequence is not an object");
  }
  // What run.json may hold: no sequence, no meter, a null bench (a daemon without a bench
  // config text), each setting absent.
  for (const json& fine :
       {json::object(), json{{"bench", nullptr}}, json{{"sequence", json::object()}},
        json{{"sequence", {{"meter", json::object()}}}}}) {
    const auto options = calibration_options_for_run(fine);
    EXPECT_DOUBLE_EQ(options.type_b.meter_range_v, 0) << fine;
    EXPECT_DOUBLE_EQ(options.type_b.meter_nplc, 10) << fine;
    EXPECT_TRUE(options.type_b.meter_autozero) << fine;
  }
}

TEST(BudgetInputs, ARunInfoGivesWhatItsRunJsonGives) {
  records::RunInfo run;
  run.bench = bench_with_inputs();
  run.sequence = json{{"meter", {{"range_v", 10}, {"nplc", 1}, {"autozero", "off"}}}};
  const auto typed = calibration_options_for_run(run);
  const auto from_json = calibration_options_for_run(records::to_json(run));
  EXPECT_DOUBLE_EQ(typed.type_b.meter_range_v, 10);
  EXPECT_DOUBLE_EQ(typed.type_b.meter_nplc, 1);
  EXPECT_FALSE(typed.type_b.meter_autozero);
  EXPECT_DOUBLE_EQ(typed.type_b.local_gravity_m_s2, 9.80891);
  EXPECT_DOUBLE_EQ(from_json.type_b.meter_range_v, typed.type_b.meter_range_v);
  EXPECT_DOUBLE_EQ(from_json.type_b.meter_nplc, typed.type_b.meter_nplc);
  EXPECT_EQ(from_json.type_b.meter_autozero, typed.type_b.meter_autozero);
  EXPECT_DOUBLE_EQ(from_json.type_b.local_gravity_m_s2, typed.type_b.local_gravity_m_s2);

  run.sequence = json{{"meter", "fast"}};
  try {
    calibration_options_for_run(run, "r.json");
    ADD_FAILURE();
  } catch (const RunJsonError& e) {
    EXPECT_STREQ(e.what(), "r.json: /sequence/meter is not an object");
  }
}

}  // namespace
}  // namespace calbench::daemon
