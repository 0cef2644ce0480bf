// Calibrations on several threads at once (the sweep calibrator and an HTTP worker building a
// report do this): each gives what it gives alone. Under ThreadSanitizer (make sanitize) this is
// also the check that the calibration module shares no mutable state between threads (std::lgamma
// wrote glibc's global signgam from the lack-of-fit F test).
#include <gtest/gtest.h>

#include <string>
#include <thread>
#include <vector>

#include "calbench/calibration/calibrate.hpp"
#include "calbench/calibration/readings_csv.hpp"
#include "calbench/calibration/result_json.hpp"

namespace calbench::calibration {
namespace {

const std::string paper_example =
    std::string(CALBENCH_SOURCE_DIR) + "/calibration/data/paper-example.csv";

std::string calibrated(const std::vector<Position>& positions, const CalibrationOptions& options) {
  return to_json_text(calibrate(positions, Method::all, options));
}

TEST(ConcurrentCalibration, TwoThreadsCalibratingAtOnceEachGetTheSingleThreadedResult) {
  const std::vector<Position> positions = group_positions(read_readings_csv(paper_example));
  CalibrationOptions options;
  options.monte_carlo.trials = 2000;  // the Monte Carlo's generators too
  const std::string alone = calibrated(positions, options);
  constexpr int rounds = 3;
  std::vector<std::string> results[2];
  {
    std::vector<std::jthread> threads;
    for (std::vector<std::string>& out : results)
      threads.emplace_back([&positions, &options, &out] {
        for (int i = 0; i < rounds; ++i) out.push_back(calibrated(positions, options));
      });
  }
  for (const std::vector<std::string>& out : results) {
    ASSERT_EQ(out.size(), std::size_t(rounds));
    for (const std::string& text : out) EXPECT_EQ(text, alone);
  }
}

// The budgets of one calibration computed at once (the run's last calibration does this, during
// the park): the same text, to the byte, as one after the other.
TEST(ConcurrentCalibration, BudgetsOnSeveralThreadsGiveTheSerialResult) {
  const std::vector<Position> positions = group_positions(read_readings_csv(paper_example));
  CalibrationOptions options;
  options.monte_carlo.trials = 2000;
  options.threads = 1;
  const std::string serial = calibrated(positions, options);
  ASSERT_NE(serial.find("\"uncertainty_budget\""), std::string::npos);
  for (const std::size_t threads : {2u, 3u, 16u}) {
    options.threads = threads;
    EXPECT_EQ(calibrated(positions, options), serial) << threads << " threads";
  }
}

}  // namespace
}  // namespace calbench::calibration
