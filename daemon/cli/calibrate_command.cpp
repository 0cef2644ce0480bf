#include <CLI/CLI.hpp>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>

#include "calbench/calibration/calibrate.hpp"
#include "calbench/calibration/readings_csv.hpp"
#include "calbench/calibration/result_json.hpp"
#include "commands.hpp"
#include "output_file.hpp"
#include "table.hpp"

namespace calbench::cli {
namespace {

struct CalibrateOptions {
  std::string file;
  std::string method = "all";
  std::string json_path;
  int harmonics = 3;
};

int run_calibrate(const CalibrateOptions& options) {
  using namespace calbench::calibration;
  const auto method = method_from_name(options.method);
  if (!method) {
    std::cerr << "calbench calibrate: --method " << options.method
              << " is not one of paper, tumble, matrix, norm, all\n";
    return exit_bad_input;
  }
  CalibrationResult result;
  std::size_t reading_count = 0, position_count = 0;
  try {
    const std::vector<Reading> readings = read_readings_csv(options.file);
    const std::vector<Position> positions = group_positions(readings);
    reading_count = readings.size();
    position_count = positions.size();
    CalibrationOptions calibration_options;
    calibration_options.tumble.harmonics = options.harmonics;
    result = calibrate(positions, *method, calibration_options);
  } catch (const InputError& e) {
    std::cerr << "calbench calibrate: " << e.what() << "\n";
    return exit_bad_input;
  } catch (const CalibrationError& e) {
    std::cerr << "calbench calibrate: " << options.file << ": " << e.what() << "\n";
    return exit_bad_input;
  }

  std::cout << options.file << ": " << position_count << " positions, " << reading_count
            << " readings\n\n"
            << calibration_table(result);
  if (!options.json_path.empty()) {
    try {
      write_file_atomically(options.json_path, to_json(result).dump(2) + "\n");
    } catch (const std::exception& e) {
      std::cerr << "calbench calibrate: " << e.what() << "\n";
      return exit_failure;
    }
  }
  return exit_done;
}

}  // namespace

void add_calibrate_command(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<CalibrateOptions>();
  CLI::App* sub = app.add_subcommand("calibrate", "calibrate from a readings CSV, offline");
  sub->add_option("FILE", options->file, "readings CSV (README: Readings CSV)")->required();
  sub->add_option("--method", options->method, "paper, tumble, matrix, norm or all (default)");
  sub->add_option("--json", options->json_path, "write the calbench.calibration/1 JSON here");
  sub->add_option("--harmonics", options->harmonics,
                  "highest harmonic of the tumble fit (default 3)")
      ->check(CLI::Range(1, 64));
  sub->callback([options, &exit_code] { exit_code = run_calibrate(*options); });
}

}  // namespace calbench::cli
