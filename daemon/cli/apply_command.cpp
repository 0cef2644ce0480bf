#include <CLI/CLI.hpp>
#include <cstdio>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <sstream>

#include "calbench/calibration/readings_csv.hpp"
#include "calbench/calibration/result_json.hpp"
#include "commands.hpp"
#include "output_file.hpp"

namespace calbench::cli {
namespace {

using namespace calbench::calibration;

struct ApplyOptions {
  std::string calibration_path;
  std::string file;
  std::string output_path;
};

std::string number_or_empty(const std::optional<double>& v) {
  if (!v) return "";
  char buffer[32];
  std::snprintf(buffer, sizeof buffer, "%.9f", *v);
  return buffer;
}

// One CSV row per reading: the calibrated specific force by every method the calibration has.
std::string calibrated_csv(const CalibrationResult& cal, const std::vector<Reading>& readings) {
  std::ostringstream out;
  out << "line,axis,angle_deg";
  const auto has_paper = [&](int c) {
    return cal.axes[std::size_t(c)] && cal.axes[std::size_t(c)]->paper;
  };
  const auto has_tumble = [&](int c) {
    return cal.axes[std::size_t(c)] && cal.axes[std::size_t(c)]->tumble;
  };
  for (int c = 0; c < 3; ++c)
    if (has_paper(c))
      out << ",paper_a_"
          << "xyz"[c] << "_g";
  for (int c = 0; c < 3; ++c)
    if (has_tumble(c))
      out << ",tumble_a_"
          << "xyz"[c] << "_g";
  if (cal.matrix) out << ",matrix_a_x_g,matrix_a_y_g,matrix_a_z_g";
  if (cal.norm) out << ",norm_a_x_g,norm_a_y_g,norm_a_z_g";
  out << "\n";

  for (const Reading& r : readings) {
    out << r.source_line << ","
        << (r.axis_under_test ? std::string(1, name_of(*r.axis_under_test)) : "") << ","
        << number_or_empty(r.angle_deg);
    for (int c = 0; c < 3; ++c)
      if (has_paper(c))
        out << ","
            << number_or_empty(r.output[c]
                                   ? std::optional(apply_paper(*cal.axes[c]->paper, *r.output[c]))
                                   : std::nullopt);
    for (int c = 0; c < 3; ++c)
      if (has_tumble(c))
        out << ","
            << number_or_empty(r.output[c]
                                   ? std::optional(apply_tumble(*cal.axes[c]->tumble, *r.output[c]))
                                   : std::nullopt);
    const bool all_three = r.output[0] && r.output[1] && r.output[2];
    const Vector3 u = all_three ? Vector3{*r.output[0], *r.output[1], *r.output[2]} : Vector3{};
    if (cal.matrix) {
      const Vector3 f = all_three ? apply_matrix(*cal.matrix, u) : Vector3{};
      for (int c = 0; c < 3; ++c) out << "," << (all_three ? number_or_empty(f[c]) : "");
    }
    if (cal.norm) {
      const Vector3 f = all_three ? apply_norm(*cal.norm, u) : Vector3{};
      for (int c = 0; c < 3; ++c) out << "," << (all_three ? number_or_empty(f[c]) : "");
    }
    out << "\n";
  }
  return out.str();
}

int run_apply(const ApplyOptions& options) {
  CalibrationResult cal;
  try {
    std::ifstream in(options.calibration_path);
    if (!in) throw std::runtime_error("cannot open the file for reading");
    cal = calibration_from_json(nlohmann::json::parse(in));
  } catch (const nlohmann::json::parse_error& e) {
    std::cerr << "calbench apply: " << options.calibration_path << ": not JSON: " << e.what()
              << "\n";
    return exit_bad_input;
  } catch (const std::exception& e) {
    std::cerr << "calbench apply: " << options.calibration_path << ": " << e.what() << "\n";
    return exit_bad_input;
  }
  std::vector<Reading> readings;
  try {
    readings = read_readings_csv(options.file);
  } catch (const InputError& e) {
    std::cerr << "calbench apply: " << e.what() << "\n";
    return exit_bad_input;
  }
  const std::string csv = calibrated_csv(cal, readings);
  if (options.output_path.empty()) {
    std::cout << csv;
    return std::cout.good() ? exit_done : exit_failure;
  }
  try {
    write_file_atomically(options.output_path, csv);
  } catch (const std::exception& e) {
    std::cerr << "calbench apply: " << e.what() << "\n";
    return exit_failure;
  }
  return exit_done;
}

}  // namespace

void add_apply_command(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<ApplyOptions>();
  CLI::App* sub = app.add_subcommand("apply", "write calibrated accelerations for a readings CSV");
  sub->add_option("--calibration", options->calibration_path, "calbench.calibration/1 JSON")
      ->required();
  sub->add_option("FILE", options->file, "readings CSV")->required();
  sub->add_option("--output", options->output_path,
                  "write the CSV here instead of standard output");
  sub->callback([options, &exit_code] { exit_code = run_apply(*options); });
}

}  // namespace calbench::cli
