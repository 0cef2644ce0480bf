// Internal: the tumble fit's design (which terms the data determine, the regressors) and the
// inversion of the harmonic coefficients into the physical parameters. Shared by the fit and
// by its uncertainty budget, which refits the same design many times.
#pragma once

#include <Eigen/Dense>
#include <span>
#include <vector>

#include "tumble_geometry.hpp"

namespace calbench::calibration::detail {

// One regressor column of the tumble design: which term and its harmonic order.
struct Term {
  enum Kind { constant, cosine, sine, output_axis } kind;
  int order = 0;
};

// Column of each coefficient the inversion needs, -1 where the term is not in the design.
struct Slots {
  int a0 = -1, a1 = -1, b1 = -1, a2 = -1, b2 = -1, a3 = -1, c_o = -1;
};

// The physical parameters as functions of the regression coefficients (calibration-models.md
// section 2). Order: K1, K0, bias_v, K2, K3, d_p, K_ip, d_o; NaN where the term is absent.
inline constexpr int parameter_count = 8;
Eigen::VectorXd parameters_of(const Eigen::VectorXd& coefficients, const Slots& slots);

double regressor_at(const Term& term, double a_i, double a_p, double a_o);
// sum over c of coefficients(c) x regressor_at(terms[c], a_i, a_p, a_o), summed in the terms'
// order, with one power (a_i + j a_p)^k for a cosine and a sine of order k that follow each
// other: the same number as the sum of regressor_at's, to the bit.
double model_at(const std::vector<Term>& terms, const Eigen::VectorXd& coefficients, double a_i,
                double a_p, double a_o);
Eigen::MatrixXd design_of(const std::vector<Term>& terms, const TumbleGeometry& geometry);

struct TumbleDesign {
  std::vector<const Position*> used;  // in fit order
  TumbleGeometry geometry;
  std::vector<Term> terms;
  Eigen::MatrixXd x;
  Slots slots;
};

// Selects the positions and the terms the data determine; throws CalibrationError naming the
// axis when they cannot determine a tumble fit.
TumbleDesign tumble_design(std::span<const Position> positions, Axis axis, int harmonics);

}  // namespace calbench::calibration::detail
