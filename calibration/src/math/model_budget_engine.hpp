// Internal: the budget of a model that is a function of the positions' outputs, made by refits
// under each input (law of propagation) and with every input drawn (Monte Carlo). The models of
// model_budget.cpp describe themselves as a ModelProblem.
#pragma once

#include <Eigen/Dense>
#include <array>
#include <functional>
#include <string>
#include <vector>

#include "calbench/calibration/model_budget.hpp"

namespace calbench::calibration::detail {

// One position the model uses, in the frame of the model's forward response.
struct CampaignPoint {
  Eigen::Vector3d force = Eigen::Vector3d::Zero();  // the nominal specific force, g
  Eigen::Vector3d axis = Eigen::Vector3d::UnitZ();  // the stage's rotation axis there (unit)
  std::array<double, 3> readings{1, 1, 1};          // per channel
};

struct ModelProblem {
  std::vector<CampaignPoint> points;
  Eigen::MatrixXd outputs;         // points x 3, the position means (unused channels 0)
  std::array<bool, 3> channels{};  // which channels the model reads
  // The fitted sensor's outputs at a specific force (how a turned or tilted position reads).
  std::function<Eigen::Vector3d(const Eigen::Vector3d& force)> response;
  // The model's quantities from the outputs (points x 3).
  std::function<Eigen::VectorXd(const Eigen::MatrixXd& outputs)> estimate;
  // Optional: d quantities / d outputs at the fit (quantities x 3 points, column 3 r + c), where
  // the model has it in closed form; otherwise central differences of `estimate`.
  std::function<Eigen::MatrixXd()> output_jacobian;
  // Optional, before output_jacobian: the same one point at a time, d quantities / d outputs of
  // point r (quantities x 3, column c) into `columns`. The budget then holds no matrix that
  // grows with the campaign (3 n columns of every quantity).
  std::function<void(std::size_t r, Eigen::MatrixXd& columns)> output_jacobian_at;
  std::vector<std::pair<std::string, std::string>> keys;  // per quantity: JSON key, unit
  // The values the model's fit reports (the budget's values, to the last digit); empty: the
  // estimate of the outputs.
  Eigen::VectorXd reported;
  // Type A per channel: the standard deviation of a position mean (or of a reading, with
  // type_a_per_reading), its dof, what it is; whether the angle scatter and the resolution are
  // inside it (the scatter about a fit over the positions).
  std::array<double, 3> type_a_sigma_v{};
  std::array<double, 3> type_a_dof{};
  std::string type_a_source;
  bool type_a_per_reading = false;
  bool type_a_holds_angles = true;
};

// Consumes the problem: before the Monte Carlo's draws are made (trials > 0), its points, the
// response and the Jacobian's functions are freed, and where the trials sum the meters' errors
// through their effects (above per_position_at_most points, or through_estimator) its outputs
// and the estimate with what it holds too. A lambda of the problem may still refer to the
// problem itself.
ModelBudget model_budget(ModelProblem&& problem, const TypeBInputs& inputs,
                         const MonteCarloOptions& mc);

// The paper constants' d (mean, half-range of channel `channel`) / d outputs (2 x 3 points,
// column 3 r + c): the central differences model_budget takes of an estimate (at
// h = 1e-6 max(1, |y|)), in closed form from the largest and smallest of the other points.
Eigen::MatrixXd paper_constants_output_jacobian(const Eigen::MatrixXd& outputs, int channel);

}  // namespace calbench::calibration::detail
