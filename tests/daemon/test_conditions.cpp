// The journal's conditions record (the environment sensor's readings): its JSON form, its
// summary, the budget's measured temperature, the report's rows; and a journal without it
// (every journal before the sensor) reads, budgets and reports as before.
#include <gtest/gtest.h>

#include <cmath>
#include <sstream>

#include "calbench/records/conditions.hpp"
#include "calbench/records/journal.hpp"
#include "engine/budget_inputs.hpp"
#include "engine/report.hpp"
#include "engine/run_files.hpp"

namespace calbench::daemon {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

const fs::path source_dir = CALBENCH_SOURCE_DIR;

records::Conditions conditions(double t, std::optional<double> rh, const char* when,
                               std::size_t position) {
  return records::Conditions{"room", t, rh, when, 2, position, 1.5 * double(position)};
}

TEST(ConditionsRecord, ReadsTypedAndWritesBackTheSameLine) {
  const records::Record r{conditions(23.1, 45.6, "sweep_start", 0), "2026-12-24T12:00:00.000001Z"};
  const std::string line = records::to_line(r);
  EXPECT_EQ(line,
            "{\"instrument\":\"room\",\"position\":0,\"relative_humidity_pct\":45.6,\"step\":2,"
            "\"temperature_degc\":23.1,\"time\":\"2026-12-24T12:00:00.000001Z\",\"time_s\":0.0,"
            "\"type\":\"conditions\",\"when\":\"sweep_start\"}");
  const records::Record back = records::record_from_json(json::parse(line));
  ASSERT_TRUE(back.get<records::Conditions>()) << "read as " << records::name_of(back.body);
  EXPECT_EQ(back, r);
  // A temperature-only transmitter: humidity null.
  const records::Record t_only{conditions(-5.5, std::nullopt, "positions", 4), ""};
  EXPECT_EQ(records::record_from_json(records::to_json(t_only)), t_only);
}

TEST(ConditionsRecord, AWrongShapeNamesThePointer) {
  try {
    (void)records::record_from_json(
        json{{"type", "conditions"}, {"instrument", "room"}, {"temperature_degc", "warm"}});
    FAIL();
  } catch (const records::RecordError& e) {
    EXPECT_EQ(e.pointer(), "/temperature_degc");
  }
  try {
    (void)records::record_from_json(json{{"type", "conditions"}, {"instrument", "room"}});
    FAIL();
  } catch (const records::RecordError& e) {
    EXPECT_EQ(e.pointer(), "/temperature_degc");
  }
}

TEST(ConditionsRecord, TheSummaryHasTheExtremesAndTheMeans) {
  records::JournalSummary s;
  s.add(records::Record{conditions(23.0, 44.0, "sweep_start", 0), ""});
  s.add(records::Record{conditions(23.4, 46.0, "sweep_end", 5), ""});
  s.add(records::Record{conditions(22.9, std::nullopt, "sweep_start", 6), ""});
  ASSERT_TRUE(s.conditions);
  EXPECT_EQ(s.conditions->count, 3u);
  const json j = records::to_json(*s.conditions);
  EXPECT_EQ(j["instrument"], "room");
  EXPECT_EQ(j["readings"], 3);
  EXPECT_DOUBLE_EQ(j["temperature_degc"]["min"].get<double>(), 22.9);
  EXPECT_DOUBLE_EQ(j["temperature_degc"]["max"].get<double>(), 23.4);
  EXPECT_NEAR(j["temperature_degc"]["mean"].get<double>(), (23.0 + 23.4 + 22.9) / 3, 1e-12);
  EXPECT_DOUBLE_EQ(j["relative_humidity_pct"]["mean"].get<double>(), 45.0);
  EXPECT_DOUBLE_EQ(j["first_time_s"].get<double>(), 0.0);
  EXPECT_DOUBLE_EQ(j["last_time_s"].get<double>(), 9.0);
}

TEST(ConditionsRecord, AnOldJournalHasNoneAndReadsAsBefore) {
  const fs::path journal = source_dir / "tests/daemon/data/legacy-run/journal.jsonl";
  EXPECT_FALSE(derive_from_journal(journal).summary.conditions);
  EXPECT_TRUE(records::run_conditions_json(journal).is_null());
  // Its budget is the declared one, with or without the (absent) measured conditions.
  const records::RunInfo run =
      records::read_run_info(source_dir / "tests/daemon/data/legacy-run/run.json");
  const auto before = calibration_options_for_run(run);
  const auto after = calibration_options_for_run(run, std::nullopt);
  EXPECT_EQ(before.type_b.temperature_c, after.type_b.temperature_c);
  EXPECT_EQ(before.type_b.temperature_source, after.type_b.temperature_source);
}

TEST(MeasuredConditions, TheBudgetTakesTheMeasuredTemperatureWithItsUncertainty) {
  calibration::TypeBInputs t;
  t.temperature_c = 23.5;  // declared
  t.temperature_u_c = 0.3;
  t.scale_tempco_per_k = 1e-4;
  MeasuredConditions m;
  apply_measured_conditions(t, m);  // nothing measured: nothing changes
  EXPECT_EQ(t.temperature_c, 23.5);
  EXPECT_EQ(t.temperature_u_c, 0.3);
  instruments::EnvironmentConfig sensor;
  sensor.name = "room";
  m.sensor = sensor;  // xy-md02: +/-0.5 degC, 0.1 degC counts
  m.so_far.emplace();
  m.so_far->add(conditions(22.8, 45, "sweep_start", 0));
  m.so_far->add(conditions(23.2, 44, "sweep_end", 5));
  apply_measured_conditions(t, m);
  EXPECT_DOUBLE_EQ(*t.temperature_c, 23.0);
  EXPECT_NEAR(t.temperature_u_c, std::sqrt(0.25 / 3 + 0.01 / 12 + 0.16 / 12), 1e-12);
  EXPECT_EQ(t.scale_tempco_per_k, 1e-4) << "the declared coefficients stay";
  EXPECT_NE(t.temperature_source.find("measured by room (2 readings, 22.80..23.20 deg C)"),
            std::string::npos)
      << t.temperature_source;
  EXPECT_NE(t.temperature_source.find("+/-0.5 deg C (XY-MD02"), std::string::npos)
      << t.temperature_source;
}

std::string conditions_rows(const json& run, const ReportData& data) {
  const std::string page = report_html(run, "", std::nullopt, data);
  const auto from = page.find("<h2>Measurement conditions</h2>");
  return page.substr(from, page.find("</table>", from) - from);
}

TEST(ReportConditions, MeasuredConditionsWithMinAndMax) {
  const json run{{"id", "r1"},
                 {"state", "completed"},
                 {"sequence", {{"name", "s"}, {"metadata", {{"temperature_c", 23.5}}}}}};
  ReportData data;
  const std::string declared = conditions_rows(run, data);
  EXPECT_NE(
      declared.find(
          "<tr><th>temperature</th><td class='l'>23.5 &deg;C (as recorded with the run)</td></tr>"),
      std::string::npos)
      << declared;
  EXPECT_EQ(conditions_rows(json{{"id", "r2"}, {"state", "completed"}}, data)
                    .find("<tr><th>temperature</th><td class='l'>not recorded (no environment "
                          "sensor on the bench)</td></tr>") != std::string::npos,
            true);
  data.conditions.emplace();
  data.conditions->add(conditions(22.84, 45.2, "sweep_start", 0));
  data.conditions->add(conditions(23.36, 44.0, "sweep_end", 5));
  const std::string measured = conditions_rows(run, data);
  EXPECT_NE(measured.find("<tr><th>temperature</th><td class='l'>23.1 &deg;C mean (min 22.8 "
                          "&deg;C, max 23.4 &deg;C; 2 readings of room"),
            std::string::npos)
      << measured;
  EXPECT_NE(measured.find("<tr><th>relative humidity</th><td class='l'>44.6 % mean (min 44.0 %, "
                          "max 45.2 %)</td></tr>"),
            std::string::npos)
      << measured;
  EXPECT_NE(measured.find("declared temperature"), std::string::npos);
}

}  // namespace
}  // namespace calbench::daemon
