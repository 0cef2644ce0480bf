// The calibration result as JSON, schema "calbench.calibration/1" (README "Calibration JSON").
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "calbench/calibration/calibrate.hpp"

namespace calbench::calibration {

inline constexpr const char* calibration_schema = "calbench.calibration/1";

nlohmann::json to_json(const CalibrationResult& result);

// What `j = to_json(result)`, then `j[key] = value` for each of top_level_members, then
// `j.dump()` gives, byte for byte, without building the per-position residual entries of the
// tumbles as a tree: those are most of the tree's size (about 2 MB at 3240 positions, where the
// text is 0.34 MB), and are written as text one number at a time instead.
std::string to_json_text(const CalibrationResult& result,
                         const nlohmann::json& top_level_members = nlohmann::json::object());
// Reads back what apply needs; throws InputError-free std::runtime_error naming the key.
CalibrationResult calibration_from_json(const nlohmann::json& document);

}  // namespace calbench::calibration
