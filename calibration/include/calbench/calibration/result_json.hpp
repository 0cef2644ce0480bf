// The calibration result as JSON, schema "calbench.calibration/1" (README "Calibration JSON").
#pragma once

#include <nlohmann/json_fwd.hpp>

#include "calbench/calibration/calibrate.hpp"

namespace calbench::calibration {

inline constexpr const char* calibration_schema = "calbench.calibration/1";

nlohmann::json to_json(const CalibrationResult& result);
// Reads back what apply needs; throws InputError-free std::runtime_error naming the key.
CalibrationResult calibration_from_json(const nlohmann::json& document);

}  // namespace calbench::calibration
