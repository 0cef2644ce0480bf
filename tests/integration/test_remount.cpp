// Issue 23 item 7, end to end: sequences/remount-3axis.json on calbench-sim and calbenchd (the
// real executables on loopback): the run waits for the operator at each remount, the prompts
// are acknowledged through the API, and calibration.json's every tumble budget holds the
// reproducibility over 3 mounts as a Type A term whose u is the standard deviation of the three
// mounts calibrated here on their own, from readings.csv; report.html prints it.
#include <gtest/gtest.h>

#include <chrono>
#include <cmath>
#include <sstream>
#include <thread>

#include "bench_processes.hpp"
#include "calbench/calibration/readings_csv.hpp"
#include "calbench/calibration/reproducibility.hpp"
#include "calbench/calibration/result_json.hpp"
#include "engine/budget_inputs.hpp"
#include "test_time.hpp"

namespace calbench::testing {
namespace {

using nlohmann::json;

// Polls the run until it waits for the operator with a prompt holding `text` (the run goes on
// between the prompts: the event stream would have to be followed from before the first one).
json wait_for_prompt(const BenchProcesses& bench, const std::string& id, const std::string& text) {
  const auto deadline =
      std::chrono::steady_clock::now() + test_support::within(std::chrono::seconds(120));
  for (;;) {
    const json run = json::parse(bench.api().get("/api/v1/runs/" + id).body);
    if (run.value("state", "") == "waiting-for-operator" &&
        run.value("prompt", "").find(text) != std::string::npos)
      return run;
    if (run.value("state", "") == "completed" || run.value("state", "") == "failed" ||
        std::chrono::steady_clock::now() > deadline) {
      ADD_FAILURE() << "no prompt \"" << text << "\": " << run.dump();
      return run;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

TEST(Remount, ThreeMountsAcknowledgedThroughTheApiGiveTheReproducibilityAsTypeA) {
  BenchProcesses bench("remount", 0.0);
  const std::string id = bench.submit(source_dir / "sequences" / "remount-3axis.json");
  for (const char* prompt : {"Remount 2 of 3", "Remount 3 of 3"}) {
    const json waiting = wait_for_prompt(bench, id, prompt);
    // The positions of the mounts before it are measured, none of the next.
    const int mount = prompt[8] - '0';
    EXPECT_EQ(waiting["progress"]["done"], (mount - 1) * 36) << prompt;
    ASSERT_EQ(bench.api().post("/api/v1/runs/" + id + "/ack", "").status, 202);
  }
  ASSERT_EQ(bench.wait_for_end(id), "completed") << slurp(bench.dir() / "daemon.log");
  const fs::path run_dir = bench.run_dir(id);
  const json calibration = read_json(run_dir / "calibration.json");
  const json run = read_json(run_dir / "run.json");

  // Each mount on its own, from readings.csv (36 positions a mount, in order), with the run's
  // budget inputs.
  const auto rows = calibration::read_readings_csv(run_dir / "readings.csv");
  ASSERT_EQ(rows.size(), 108u);
  calibration::CalibrationOptions options = daemon::calibration_options_for_run(run);
  options.monte_carlo.trials = 0;
  std::vector<json> mounts;
  for (std::size_t m = 0; m < 3; ++m) {
    const std::vector<calibration::Reading> mount(rows.begin() + std::ptrdiff_t(36 * m),
                                                  rows.begin() + std::ptrdiff_t(36 * (m + 1)));
    const auto positions = calibration::group_positions(mount);
    daemon::resolve_autorange(options.type_b, positions);
    mounts.push_back(calibration::to_json(
        calibration::calibrate(positions, calibration::Method::tumble, options)));
  }

  std::size_t terms = 0;
  for (const char* axis : {"X", "Y", "Z"}) {
    const json& budget = calibration["axes"][axis]["tumble"]["uncertainty_budget"];
    for (const auto& [key, b] : budget.items()) {
      if (!b.is_object() || !b.contains("contributions")) continue;
      SCOPED_TRACE(std::string(axis) + " " + key);
      const json* term = nullptr;
      for (const json& c : b["contributions"])
        if (c["source"].get<std::string>().rfind("reproducibility over 3 mounts", 0) == 0)
          term = &c;
      ASSERT_NE(term, nullptr) << b["contributions"].dump();
      EXPECT_EQ((*term)["type"], "A");
      EXPECT_EQ((*term)["dof"], 2.0);
      EXPECT_TRUE((*term)["counted"].get<bool>());
      std::vector<double> values;
      for (const json& m : mounts)
        values.push_back(m["axes"][axis]["tumble"]["uncertainty_budget"][key]["value"]);
      double mean = 0, squares = 0;
      for (double v : values) mean += v / 3;
      for (double v : values) squares += (v - mean) * (v - mean);
      const double s = std::sqrt(squares / 2);
      EXPECT_NEAR((*term)["value"].get<double>(), s, 1e-9 * s + 1e-300);
      EXPECT_NEAR((*term)["contribution"].get<double>(), s / std::sqrt(3.0), 1e-9 * s + 1e-300);
      // Counted: the combined u holds it.
      EXPECT_GE(b["combined"].get<double>(), (*term)["contribution"].get<double>());
      ++terms;
    }
  }
  EXPECT_GE(terms, 3u * 5u);

  // The journal: the two prompts and the two acknowledgements; the report prints the term.
  std::istringstream journal(slurp(run_dir / "journal.jsonl"));
  int prompts = 0, acks = 0;
  for (std::string line; std::getline(journal, line);) {
    if (line.empty()) continue;
    const std::string type = json::parse(line).value("type", "");
    prompts += type == "prompt";
    acks += type == "ack";
  }
  EXPECT_EQ(prompts, 2);
  EXPECT_EQ(acks, 2);
  EXPECT_NE(slurp(run_dir / "report.html").find("reproducibility over 3 mounts"),
            std::string::npos);
}

}  // namespace
}  // namespace calbench::testing
