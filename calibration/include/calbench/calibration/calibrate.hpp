// One entry point for every method: what applies follows from the data's columns.
#pragma once

#include <string>
#include <vector>

#include "calbench/calibration/matrix.hpp"
#include "calbench/calibration/norm.hpp"
#include "calbench/calibration/paper.hpp"
#include "calbench/calibration/tumble.hpp"

namespace calbench::calibration {

enum class Method { all, paper, tumble, matrix, norm };
std::optional<Method> method_from_name(std::string_view name);
std::string_view name_of(Method method);

struct CalibrationOptions {
  TumbleOptions tumble;
  NormOptions norm;
};

struct AxisCalibration {
  Axis axis = Axis::x;
  std::size_t positions = 0;
  std::size_t readings = 0;
  std::optional<PaperConstants> paper;
  std::optional<TumbleFit> tumble;
};

struct NotComputed {
  std::string what;  // "paper X", "matrix", ...
  std::string reason;
};

struct CalibrationResult {
  std::array<std::optional<AxisCalibration>, 3> axes;
  std::optional<MatrixFit> matrix;
  std::optional<NormFit> norm;
  std::vector<NotComputed> not_computed;  // with Method::all: what could not run, and why
};

// With Method::all every method whose columns are present runs, and one that cannot is listed
// in not_computed. A method asked for by name that cannot run throws CalibrationError.
CalibrationResult calibrate(std::span<const Position> positions, Method method,
                            const CalibrationOptions& options = {});

}  // namespace calbench::calibration
