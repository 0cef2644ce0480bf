#include <CLI/CLI.hpp>
#include <filesystem>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "calbench/calibration/calibrate.hpp"
#include "calbench/calibration/readings_csv.hpp"
#include "calbench/calibration/reproducibility.hpp"
#include "calbench/calibration/result_json.hpp"
#include "calbench/jsonio/parse.hpp"
#include "calbench/records/conditions.hpp"
#include "calbench/records/journal.hpp"
#include "commands.hpp"
#include "engine/budget_inputs.hpp"
#include "output_file.hpp"
#include "table.hpp"

namespace calbench::cli {
namespace {

struct CalibrateOptions {
  std::string file;
  std::string method = "all";
  std::string json_path;
  std::string run_json;  // a run's run.json: the budget's inputs as calbenchd used them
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
  std::optional<nlohmann::json> run_json;
  if (!options.run_json.empty()) {
    std::ifstream file(options.run_json, std::ios::binary);
    std::ostringstream text;
    text << file.rdbuf();
    if (!file) {
      std::cerr << "calbench calibrate: " << options.run_json << ": cannot read the file\n";
      return exit_bad_input;
    }
    try {
      run_json = jsonio::parse(text.str());
    } catch (const jsonio::JsonInputError& e) {
      std::cerr << "calbench calibrate: " << options.run_json << ":" << e.line() << ":"
                << e.column() << ": " << e.reason() << "\n";
      return exit_bad_input;
    }
  }
  CalibrationResult result;
  std::size_t reading_count = 0, position_count = 0;
  try {
    const std::vector<Reading> readings = read_readings_csv(options.file);
    const std::vector<Position> positions = group_positions(readings);
    // A row of the daemon's readings.csv is the mean of several samples: count those.
    for (const Position& p : positions) reading_count += p.reading_count();
    position_count = positions.size();
    CalibrationOptions calibration_options;
    if (run_json) {
      // The run's measured conditions, from the journal beside its run.json (as the daemon
      // computed its calibration with them).
      const std::filesystem::path journal =
          std::filesystem::path(options.run_json).parent_path() / "journal.jsonl";
      const std::optional<records::ConditionsSummary> measured =
          std::filesystem::exists(journal) ? records::run_conditions(journal) : std::nullopt;
      calibration_options =
          daemon::calibration_options_for_run(*run_json, measured, options.run_json);
      daemon::resolve_autorange(calibration_options.type_b, positions);
    }
    calibration_options.tumble.harmonics = options.harmonics;
    calibration_options.threads = std::max(1u, std::thread::hardware_concurrency());
    result = calibrate(positions, *method, calibration_options);
    add_reproducibility(result, readings, calibration_options);  // where the rows remount
  } catch (const InputError& e) {
    std::cerr << "calbench calibrate: " << e.what() << "\n";
    return exit_bad_input;
  } catch (const CalibrationError& e) {
    std::cerr << "calbench calibrate: " << options.file << ": " << e.what() << "\n";
    return exit_bad_input;
  } catch (const daemon::RunJsonError& e) {  // names the --run file and the pointer
    std::cerr << "calbench calibrate: " << e.what() << "\n";
    return exit_bad_input;
  } catch (const records::JournalError& e) {  // the journal beside --run, naming its line
    std::cerr << "calbench calibrate: " << e.what() << "\n";
    return exit_bad_input;
  }

  std::cout << options.file << ": " << position_count << " positions, " << reading_count
            << " readings\n\n"
            << calibration_table(result);
  if (!options.json_path.empty() &&
      !write_result_file("calibrate", options.json_path, to_json(result).dump(2) + "\n"))
    return exit_failure;
  return exit_done;
}

}  // namespace

void add_calibrate_command(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<CalibrateOptions>();
  CLI::App* sub = add_readings_command(app, "calibrate", "calibrate from a readings CSV, offline",
                                       "readings CSV (docs/file-formats.md: Readings CSV)", options,
                                       run_calibrate, exit_code);
  sub->add_option("--method", options->method, "paper, tumble, matrix, norm or all (default)");
  sub->add_option("--json", options->json_path, "write the calbench.calibration/1 JSON here");
  sub->add_option("--run", options->run_json,
                  "a run's run.json: the uncertainty budget's inputs as calbenchd used them (the "
                  "bench config's uncertainty_inputs, the sequence's range and NPLC)");
  sub->add_option("--harmonics", options->harmonics,
                  "highest harmonic of the tumble fit (default 3)")
      ->check(CLI::Range(1, 64));
}

}  // namespace calbench::cli
