// The uncertainty budget of every model besides the tumble (issue 23): the paper's constants
// (eq. 3, eq. 6), the 12-parameter and the extended matrix, the norm model. Each quantity's
// budget is a ParameterBudget, the tumble's shape: rows by the law of propagation with
// sensitivities from refits of the model under each input, and the JCGM 101 Monte Carlo that
// refits the model with every input drawn. Pure: no I/O.
#pragma once

#include <optional>
#include <span>
#include <string>
#include <vector>

#include "calbench/calibration/matrix.hpp"
#include "calbench/calibration/norm.hpp"
#include "calbench/calibration/paper.hpp"
#include "calbench/calibration/tumble.hpp"
#include "calbench/calibration/uncertainty.hpp"

namespace calbench::calibration {

// One model's budget: per budgeted quantity (its key in calibration.json), and the members the
// tumble's budget shares.
struct ModelBudget {
  std::vector<ParameterBudget> parameters;
  double local_gravity_m_s2 = standard_gravity_m_s2;
  double local_gravity_u_m_s2 = 0;
  std::string gravity_source;
  bool monte_carlo_disagrees = false;
};

// The paper's constants of one axis; the tumble fit of the same axis gives the sensor's response
// between positions (for the angle and the tilt) and the Type A term (its residual scatter).
ModelBudget paper_budget(const PaperConstants& paper, const TumbleFit& tumble,
                         std::span<const Position> positions, const TypeBInputs& inputs,
                         const MonteCarloOptions& mc,
                         const std::optional<CrossAxisSensitivity>& cross_axis);

// The 12-parameter or the extended matrix model (fit.extended): its own residuals are the
// Type A term, its fitted model the sensor's response to an angle or a tilt.
ModelBudget matrix_budget(const MatrixFit& fit, std::span<const Position> positions,
                          const TypeBInputs& inputs, const MonteCarloOptions& mc);

// The norm model: the angles do not enter it; Type A is the scatter within positions (the
// matrix model's residuals where positions have one reading), `response` the sensor's response
// to an angle or a tilt (calibrate gives the 12-parameter model with each tumble's K2).
ModelBudget norm_budget(const NormFit& fit, const MatrixFit& response,
                        std::span<const Position> positions, const TypeBInputs& inputs,
                        const MonteCarloOptions& mc);

// The cross-axis sensitivity of a tumble's channel to its rotation axis (e_i x the pendulous
// direction), from a matrix model's row: (S_i . o) / S_ii with its u from the row's u. None
// where the tumble has no pendulous direction (angle-only data).
std::optional<CrossAxisSensitivity> cross_axis_from_matrix(const MatrixFit& matrix,
                                                           const TumbleFit& tumble);

}  // namespace calbench::calibration
