// One entry point for every method: what applies follows from the data's columns.
#pragma once

#include <string>
#include <vector>

#include "calbench/calibration/matrix.hpp"
#include "calbench/calibration/model_budget.hpp"
#include "calbench/calibration/model_check.hpp"
#include "calbench/calibration/norm.hpp"
#include "calbench/calibration/paper.hpp"
#include "calbench/calibration/tumble.hpp"
#include "calbench/calibration/uncertainty.hpp"

namespace calbench::calibration {

enum class Method { all, paper, tumble, matrix, norm };
std::optional<Method> method_from_name(std::string_view name);
std::string_view name_of(Method method);

struct CalibrationOptions {
  TumbleOptions tumble;
  NormOptions norm;
  // The bench's Type B inputs (defaults: a 34401A on its 10 V range, 1-year accuracy, NPLC 10;
  // local gravity not declared) and the Monte Carlo of the budget (trials 0: law of
  // propagation only).
  TypeBInputs type_b;
  MonteCarloOptions monte_carlo;
  bool uncertainty_budget = true;
  // The models' budgets computed at once on up to this many threads (the caller's among them).
  // The numbers do not depend on it: each budget's Monte Carlo has its own seeded generator.
  std::size_t threads = 1;
};

// Lack of fit and outliers of one model (docs/file-formats.md "Calibration JSON": lack_of_fit,
// outliers).
struct ModelCheck {
  LackOfFit lack_of_fit;
  std::vector<Outlier> outliers;
};

struct AxisCalibration {
  Axis axis = Axis::x;
  std::size_t positions = 0;
  std::size_t readings = 0;
  std::optional<PaperConstants> paper;
  std::optional<TumbleFit> tumble;
  std::optional<ModelCheck> tumble_check;
  std::optional<TumbleBudget> budget;
  std::optional<ModelBudget> paper_budget;  // of the paper's constants
};

struct NotComputed {
  std::string what;  // "paper X", "matrix", ...
  std::string reason;
};

// A calibration of a run that stopped before its plan was complete: the engine sets it, the JSON
// carries it ("partial": true, "positions_used", "positions_planned"), tables and report say it.
struct PartialRun {
  std::size_t positions_used = 0;
  std::size_t positions_planned = 0;
};

struct CalibrationResult {
  std::array<std::optional<AxisCalibration>, 3> axes;
  std::optional<MatrixFit> matrix;
  std::optional<ModelCheck> matrix_check;
  std::optional<MatrixFit> matrix_extended;
  std::optional<ModelCheck> matrix_extended_check;
  // Which three-axis model the lack-of-fit checks say to trust ("matrix", "matrix_extended", or
  // empty when none is), and why.
  std::string trusted_three_axis_model;
  std::string trust_reason;
  std::optional<NormFit> norm;
  // Every model's budget (issue 23), where its fit ran and the budget could be made.
  std::optional<ModelBudget> matrix_budget;
  std::optional<ModelBudget> matrix_extended_budget;
  std::optional<ModelBudget> norm_budget;
  std::vector<NotComputed> not_computed;  // with Method::all: what could not run, and why
  std::optional<PartialRun> partial;      // absent: the data are the whole plan (or no plan)
};

// With Method::all every method whose columns are present runs, and one that cannot is listed
// in not_computed. A method asked for by name that cannot run throws CalibrationError.
CalibrationResult calibrate(std::span<const Position> positions, Method method,
                            const CalibrationOptions& options = {});

}  // namespace calbench::calibration
