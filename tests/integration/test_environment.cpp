// The environment sensor end to end: calbench-sim serving an XY-MD02 on its Modbus link
// (config/sim-environment.json) and calbenchd reading it at the start and the end of every
// sweep and every N positions; the conditions records in the journal, the report's conditions
// with min and max, the budget's temperature from the measurement, the conditions' JSON for the
// record store; a failed sensor fails the run naming it (or, not required, leaves the run
// going); a transient fault is retried.
#include <gtest/gtest.h>

#include <cstdio>
#include <fstream>
#include <sstream>

#include "bench_processes.hpp"
#include "calbench/records/conditions.hpp"

namespace calbench::testing {
namespace {

using nlohmann::json;

const fs::path quick_sequence = source_dir / "sequences" / "quick-check.json";

std::vector<json> journal_records(const fs::path& run_dir) {
  std::vector<json> records;
  std::ifstream in(run_dir / "journal.jsonl");
  for (std::string line; std::getline(in, line);)
    if (!line.empty()) records.push_back(json::parse(line));
  return records;
}

json environment_bench(std::size_t read_every_positions, bool required) {
  json bench = read_json(source_dir / "config" / "sim-environment.json");
  bench["environment"]["read_every_positions"] = read_every_positions;
  bench["environment"]["required"] = required;
  return bench;
}

std::string one_decimal(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.1f", v);
  return b;
}

// Three sweeps of 12 positions of 30 degrees: enough for the tumble model and its budget.
fs::path tumble_sequence(const BenchProcesses& bench) {
  const fs::path sequence = bench.dir() / "tumble-12.json";
  std::ofstream(sequence) << R"({"schema": "calbench.sequence/1", "name": "tumble-12",
    "meter": {"range_v": 10, "nplc": 1, "samples_per_position": 3},
    "steps": [{"type": "home"}, {"type": "move", "stage": "index", "position_deg": 90},
      {"type": "sweep", "stage": "sweep", "axis": "X", "start_deg": 0, "step_deg": 30, "count": 12},
      {"type": "move", "stage": "index", "position_deg": 0},
      {"type": "sweep", "stage": "sweep", "axis": "Y", "start_deg": 0, "step_deg": 30, "count": 12},
      {"type": "sweep", "stage": "sweep", "axis": "Z", "start_deg": 0, "step_deg": 30, "count": 12},
      {"type": "park"}]})";
  return sequence;
}

TEST(Environment, ARunJournalsTheConditionsAndTheReportAndTheBudgetUseThem) {
  BenchProcesses bench("environment", 0.01, environment_bench(4, true));
  const std::string id = bench.submit(tumble_sequence(bench));
  ASSERT_EQ(bench.wait_for_end(id), "completed") << slurp(bench.dir() / "daemon.log");
  const std::vector<json> records = journal_records(bench.run_dir(id));

  // Three sweeps of 12 positions (0-11, 12-23, 24-35); every 4th position too.
  std::vector<std::pair<std::string, std::size_t>> reads;
  double t_min = 1e9, t_max = -1e9, t_sum = 0;
  std::map<std::size_t, std::size_t> reading_index;  // position -> record index
  for (std::size_t i = 0; i < records.size(); ++i) {
    const json& r = records[i];
    if (r["type"] == "reading") reading_index[r["position"].get<std::size_t>()] = i;
    if (r["type"] != "conditions") continue;
    EXPECT_EQ(r["instrument"], "room");
    const double t = r["temperature_degc"].get<double>();
    EXPECT_GT(t, 22.0);
    EXPECT_LT(t, 24.5);
    EXPECT_GT(r["relative_humidity_pct"].get<double>(), 40.0);
    EXPECT_LT(r["relative_humidity_pct"].get<double>(), 50.0);
    t_min = std::min(t_min, t);
    t_max = std::max(t_max, t);
    t_sum += t;
    reads.emplace_back(r["when"], r["position"].get<std::size_t>());
  }
  std::vector<std::pair<std::string, std::size_t>> expected;
  for (std::size_t first : {0u, 12u, 24u})
    expected.insert(expected.end(), {{"sweep_start", first},
                                     {"positions", first + 4},
                                     {"positions", first + 8},
                                     {"sweep_end", first + 11}});
  ASSERT_EQ(reads, expected);
  // Where in the run: before the first reading of a sweep, before its last reading (the next
  // reading journaled is that position's).
  for (std::size_t i = 0; i < records.size(); ++i) {
    const json& r = records[i];
    if (r["type"] != "conditions") continue;
    const std::size_t position = r["position"];
    std::size_t next = i + 1;
    while (next < records.size() && records[next]["type"] != "reading") ++next;
    ASSERT_LT(next, records.size());
    EXPECT_EQ(records[next]["position"], position) << r.dump();
    if (r["when"] == "sweep_end") {
      EXPECT_LT(i, reading_index.at(position));
    }
  }
  // The simulated room drifts: the extremes differ (by 0.1 degC counts).
  EXPECT_GT(t_max, t_min);

  // The conditions as the record store gets them.
  const json conditions = records::run_conditions_json(bench.run_dir(id) / "journal.jsonl");
  EXPECT_EQ(conditions["readings"], 12);
  EXPECT_DOUBLE_EQ(conditions["temperature_degc"]["min"].get<double>(), t_min);
  EXPECT_DOUBLE_EQ(conditions["temperature_degc"]["max"].get<double>(), t_max);
  EXPECT_NEAR(conditions["temperature_degc"]["mean"].get<double>(), t_sum / 12, 1e-9);

  // The report: mean, min and max instead of "not recorded".
  const std::string report = slurp(bench.run_dir(id) / "report.html");
  const std::string mean = one_decimal(conditions["temperature_degc"]["mean"].get<double>());
  EXPECT_NE(report.find("<tr><th>temperature</th><td class='l'>" + mean + " &deg;C mean (min " +
                        one_decimal(t_min) + " &deg;C, max " + one_decimal(t_max) + " &deg;C"),
            std::string::npos)
      << report.substr(report.find("Measurement conditions"), 1500);
  EXPECT_NE(report.find("<tr><th>relative humidity</th>"), std::string::npos);
  const std::size_t conditions_at = report.find("<h2>Measurement conditions</h2>");
  ASSERT_NE(conditions_at, std::string::npos);
  const std::string conditions_section =
      report.substr(conditions_at, report.find("</table>", conditions_at) - conditions_at);
  EXPECT_EQ(conditions_section.find("not recorded"), std::string::npos) << conditions_section;

  // The budget: the measured temperature, not the declared 23.5 deg C.
  const std::string calibration = slurp(bench.run_dir(id) / "calibration.json");
  EXPECT_NE(calibration.find("sensor temperature coefficient, " + mean +
                             " deg C against 25.0 deg C"
                             " (measured by room (12 readings"),
            std::string::npos);
  EXPECT_EQ(calibration.find("23.5 deg C against"), std::string::npos);
  // run.json names the sensor among the instruments.
  const json run = read_json(bench.run_dir(id) / "run.json");
  EXPECT_NE(run["instruments"]["room"].get<std::string>().find("xy-md02 T/RH transmitter"),
            std::string::npos)
      << run["instruments"].dump();
}

TEST(Environment, AFailedSensorFailsTheRunNamingIt) {
  BenchProcesses bench("environment-failed", 0.0, environment_bench(0, true));
  const json added = bench.control(
      {{"op", "add_fault"}, {"fault", {{"target", "room"}, {"kind", "sensor_failure"}}}});
  ASSERT_TRUE(added.value("ok", false)) << added.dump();
  const std::string id = bench.submit(quick_sequence);
  ASSERT_EQ(bench.wait_for_end(id), "failed") << slurp(bench.dir() / "daemon.log");
  const json status = json::parse(bench.api().get("/api/v1/runs/" + id).body);
  const std::string error = status["last_error"].get<std::string>();
  EXPECT_NE(error.find("room"), std::string::npos) << error;
  EXPECT_NE(error.find("outside the transmitter's range"), std::string::npos) << error;
  int faults = 0;
  for (const json& r : journal_records(bench.run_dir(id))) {
    EXPECT_NE(r["type"], "conditions");
    if (r["type"] == "fault") {
      ++faults;
      EXPECT_EQ(r["instrument"], "room");
      EXPECT_EQ(r["phase"], "environment");
      EXPECT_EQ(r["retryable"], false);
      EXPECT_EQ(r["command"], "read input 0x0001-0x0002 (temperature, humidity)");
    }
  }
  EXPECT_EQ(faults, 1) << "not retryable: one attempt";
}

TEST(Environment, AnOptionalSensorThatFailsLeavesTheRunGoing) {
  BenchProcesses bench("environment-optional", 0.0, environment_bench(0, false));
  const json added = bench.control(
      {{"op", "add_fault"}, {"fault", {{"target", "room"}, {"kind", "sensor_failure"}}}});
  ASSERT_TRUE(added.value("ok", false)) << added.dump();
  const std::string id = bench.submit(quick_sequence);
  ASSERT_EQ(bench.wait_for_end(id), "completed") << slurp(bench.dir() / "daemon.log");
  int faults = 0, conditions = 0;
  for (const json& r : journal_records(bench.run_dir(id))) {
    faults += r["type"] == "fault";
    conditions += r["type"] == "conditions";
  }
  EXPECT_EQ(faults, 6) << "each of the 6 reads journaled";
  EXPECT_EQ(conditions, 0);
  // No measurement: the report says so, as without a sensor.
  EXPECT_NE(slurp(bench.run_dir(id) / "report.html").find("not recorded"), std::string::npos);
}

TEST(Environment, ATransientSensorTimeoutIsRetried) {
  BenchProcesses bench("environment-transient", 0.0, environment_bench(0, true));
  // From the sensor's second request, 8 go unanswered: the link's resend and its 3 reconnects
  // (2 requests each) do not get through, the engine's retry does.
  const json added = bench.control({{"op", "add_fault"},
                                    {"fault",
                                     {{"target", "room"},
                                      {"kind", "silence"},
                                      {"when", {{"after_requests", 1}}},
                                      {"count", 8}}}});
  ASSERT_TRUE(added.value("ok", false)) << added.dump();
  const std::string id = bench.submit(quick_sequence);
  ASSERT_EQ(bench.wait_for_end(id), "completed") << slurp(bench.dir() / "daemon.log");
  int faults = 0, conditions = 0;
  for (const json& r : journal_records(bench.run_dir(id))) {
    if (r["type"] == "fault") {
      ++faults;
      EXPECT_EQ(r["instrument"], "room");
      EXPECT_EQ(r["retryable"], true);
    }
    conditions += r["type"] == "conditions";
  }
  EXPECT_EQ(faults, 1);
  EXPECT_EQ(conditions, 6) << "every read in, the retried one too";
}

}  // namespace
}  // namespace calbench::testing
