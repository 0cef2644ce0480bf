// The bench config's `uncertainty_inputs`: the Type B inputs of the budget with their source,
// the defaults when absent, and every wrong value refused with its pointer.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>

#include "calbench/instruments/bench_config.hpp"
#include "sim_bench_json.hpp"

namespace {

namespace fs = std::filesystem;
using calbench::instruments::BenchConfigError;
using calbench::instruments::parse_bench_config;
using nlohmann::json;
using ::testing::HasSubstr;

std::string first_problem(const json& doc) {
  try {
    (void)parse_bench_config(doc.dump(), "bench.json");
  } catch (const BenchConfigError& e) {
    return e.problems().front().pointer + ": " + e.problems().front().reason;
  }
  return "";
}

TEST(BenchUncertaintyInputs, AbsentKeepsThe34401ADefaultsAndTheEncoderCount) {
  json doc = sim_bench();
  doc["stages"][0]["counts_per_deg"] = 500;
  const auto cfg = parse_bench_config(doc.dump(), "bench.json");
  EXPECT_FALSE(cfg.uncertainty_inputs_declared);
  const auto& t = cfg.uncertainty_inputs;
  EXPECT_DOUBLE_EQ(t.encoder_resolution_deg, 0.002);  // one count of the sweep stage
  EXPECT_THAT(t.stage_source, HasSubstr("counts_per_deg 500"));
  EXPECT_EQ(t.meter_interval, calbench::calibration::SpecInterval::year_1);
  EXPECT_FALSE(t.meter_accuracy);
  EXPECT_DOUBLE_EQ(t.local_gravity_m_s2, 9.80665);
  EXPECT_DOUBLE_EQ(t.local_gravity_u_m_s2, 0);
  EXPECT_DOUBLE_EQ(t.levelling_bound_deg, 0);
  EXPECT_FALSE(t.temperature_c);
}

TEST(BenchUncertaintyInputs, DeclaredInputsAreReadWithTheirSources) {
  json doc = sim_bench();
  doc["uncertainty_inputs"] = json::parse(R"({
    "meter": { "interval": "90d" },
    "stage": { "repeatability_deg": 0.003, "tolerance_deg": 0.01, "source": "drive manual, table 4" },
    "levelling": { "bound_deg": 0.02, "source": "spirit level 0.02 mm/m" },
    "gravity": { "value_m_s2": 9.80891, "u_m_s2": 2e-5, "source": "survey 2019, point B12" },
    "temperature": { "value_c": 23.5, "u_c": 0.3, "scale_tempco_per_k": 1e-4,
                     "source": "ADXL335 data sheet; lab thermometer T-7" }
  })");
  const auto cfg = parse_bench_config(doc.dump(), "bench.json");
  EXPECT_TRUE(cfg.uncertainty_inputs_declared);
  const auto& t = cfg.uncertainty_inputs;
  EXPECT_EQ(t.meter_interval, calbench::calibration::SpecInterval::days_90);
  EXPECT_DOUBLE_EQ(t.encoder_resolution_deg, 0.001);
  EXPECT_DOUBLE_EQ(t.angle_repeatability_deg, 0.003);
  EXPECT_DOUBLE_EQ(t.angle_tolerance_deg, 0.01);
  EXPECT_EQ(t.stage_source, "drive manual, table 4");
  EXPECT_DOUBLE_EQ(t.levelling_bound_deg, 0.02);
  EXPECT_EQ(t.levelling_source, "spirit level 0.02 mm/m");
  EXPECT_DOUBLE_EQ(t.local_gravity_m_s2, 9.80891);
  EXPECT_DOUBLE_EQ(t.local_gravity_u_m_s2, 2e-5);
  EXPECT_EQ(t.gravity_source, "survey 2019, point B12");
  ASSERT_TRUE(t.temperature_c);
  EXPECT_DOUBLE_EQ(*t.temperature_c, 23.5);
  EXPECT_DOUBLE_EQ(t.temperature_u_c, 0.3);
  EXPECT_DOUBLE_EQ(t.reference_temperature_c, 25);
  EXPECT_DOUBLE_EQ(t.scale_tempco_per_k, 1e-4);
  EXPECT_THAT(t.temperature_source, HasSubstr("ADXL335"));

  // Another meter's accuracy, and gravity from latitude and height (GRS 80 normal gravity).
  doc["uncertainty_inputs"] = json::parse(R"({
    "meter": { "accuracy": { "reading_fraction": 4e-5, "range_fraction": 7e-6 },
               "source": "Keysight 34461A data sheet, DC voltage, 1 year" },
    "gravity": { "latitude_deg": 49.2, "height_m": 240, "u_m_s2": 5e-4, "source": "normal gravity" }
  })");
  const auto other = parse_bench_config(doc.dump(), "bench.json").uncertainty_inputs;
  ASSERT_TRUE(other.meter_accuracy);
  EXPECT_DOUBLE_EQ(other.meter_accuracy->reading_fraction, 4e-5);
  EXPECT_DOUBLE_EQ(other.meter_accuracy->range_fraction, 7e-6);
  EXPECT_THAT(other.meter_source, HasSubstr("34461A"));
  EXPECT_NEAR(other.local_gravity_m_s2,
              9.780327 * (1 + 0.0053024 * std::pow(std::sin(49.2 * M_PI / 180), 2) -
                          0.0000058 * std::pow(std::sin(2 * 49.2 * M_PI / 180), 2)) -
                  3.086e-6 * 240,
              1e-9);
  EXPECT_NEAR(other.local_gravity_m_s2, 9.8092, 0.0002);  // Brno, measured: 9.80910
  EXPECT_THAT(other.gravity_source, HasSubstr("49.2 deg, 240 m"));
}

TEST(BenchUncertaintyInputs, WrongInputsAreRefusedWithTheirPointer) {
  const auto with = [](const char* inputs) {
    json doc = sim_bench();
    doc["uncertainty_inputs"] = json::parse(inputs);
    return first_problem(doc);
  };
  EXPECT_THAT(with(R"({"meter": {"interval": "2y"}})"),
              HasSubstr("/uncertainty_inputs/meter/interval"));
  EXPECT_THAT(with(R"({"gravity": {"value_m_s2": 9.81, "u_m_s2": 1e-5}})"),
              HasSubstr("/uncertainty_inputs/gravity"));  // no source
  EXPECT_THAT(with(R"({"gravity": {"value_m_s2": 9.81, "latitude_deg": 45, "u_m_s2": 1e-5,
                                   "source": "x"}})"),
              HasSubstr("/uncertainty_inputs/gravity: give exactly one of"));
  EXPECT_THAT(with(R"({"gravity": {"value_m_s2": 98.1, "u_m_s2": 1e-5, "source": "x"}})"),
              HasSubstr("/uncertainty_inputs/gravity/value_m_s2"));  // m/s^2, not dm/s^2
  EXPECT_THAT(
      with(R"({"meter": {"accuracy": {"reading_fraction": 1e-5, "range_fraction": 1e-6}}})"),
      HasSubstr("/uncertainty_inputs/meter/source: a declared accuracy needs its source"));
  EXPECT_THAT(with(R"({"levelling": {"bound_deg": -1, "source": "x"}})"),
              HasSubstr("/uncertainty_inputs/levelling/bound_deg"));
  EXPECT_THAT(with(R"({"stage": {"encoder_resolution_deg": 0}})"),
              HasSubstr("/uncertainty_inputs/stage/encoder_resolution_deg"));
  EXPECT_THAT(with(R"({"temperature": {"u_c": 1, "source": "x"}})"),
              HasSubstr("/uncertainty_inputs/temperature"));  // no value
  EXPECT_THAT(with(R"({"gravtiy": {}})"), HasSubstr("/uncertainty_inputs/gravtiy"));
}

}  // namespace
