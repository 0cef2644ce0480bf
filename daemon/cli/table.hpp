// The readable calibration table that `calbench calibrate` prints.
#pragma once

#include <string>

#include "calbench/calibration/calibrate.hpp"

namespace calbench::cli {

std::string calibration_table(const calibration::CalibrationResult& result);

}  // namespace calbench::cli
