// The files of a run directory that are derived from its journal: readings.csv (the readings
// CSV of `calbench calibrate`, one row per position), calibration.json and report.html.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <vector>

#include "budget_inputs.hpp"

namespace calbench::daemon {

// readings.csv text from the journal's reading records (in position order, each position once).
std::string readings_csv_from_journal(const std::vector<nlohmann::json>& records);

// Calibration JSON of readings.csv text exactly as `calbench calibrate FILE --json` computes it;
// nullopt (and the reason) when no method applies yet.
std::optional<nlohmann::json> calibrate_readings_csv(const std::string& csv_text,
                                                     std::string* why = nullptr);
// With a run's budget inputs (budget_inputs.hpp: the bench's Type B inputs, the sequence's range
// and NPLC; range 0 is resolved as the meter's autorange on the data).
std::optional<nlohmann::json> calibrate_readings_csv(const std::string& csv_text,
                                                     calibration::CalibrationOptions options,
                                                     std::string* why = nullptr);

// Self-contained HTML: figures as inline SVG, tables, the run's identity.
std::string report_html(const nlohmann::json& run, const std::string& csv_text,
                        const std::optional<nlohmann::json>& calibration,
                        const std::vector<nlohmann::json>& records);

void write_atomically(const std::filesystem::path& path, const std::string& contents);

}  // namespace calbench::daemon
