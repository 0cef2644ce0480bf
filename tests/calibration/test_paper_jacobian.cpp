// The paper constants' Jacobian of a large sweep in closed form against the central differences
// the budget engine takes of any model (model_budget_engine.cpp, output_jacobian): the same
// derivatives, with a flat peak, tied extremes and a neighbour within the step.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <random>

#include "../../calibration/src/math/model_budget_engine.hpp"

namespace calbench::calibration::detail {
namespace {

// The paper's estimate of channel `a` (eq. 3's mean, eq. 6's half-range) and its central
// differences, as the engine takes them.
Eigen::VectorXd paper_estimate(const Eigen::MatrixXd& y, int a) {
  return Eigen::Vector2d(y.col(a).mean(), 0.5 * (y.col(a).maxCoeff() - y.col(a).minCoeff()));
}

Eigen::MatrixXd central_differences(const Eigen::MatrixXd& outputs, int a) {
  const Eigen::Index n = outputs.rows();
  Eigen::MatrixXd j = Eigen::MatrixXd::Zero(2, 3 * n);
  for (Eigen::Index r = 0; r < n; ++r) {
    const double h = 1e-6 * std::max(1.0, std::fabs(outputs(r, a)));
    Eigen::MatrixXd up = outputs, down = outputs;
    up(r, a) += h;
    down(r, a) -= h;
    j.col(3 * r + a) = (paper_estimate(up, a) - paper_estimate(down, a)) / (2 * h);
  }
  return j;
}

TEST(PaperJacobian, ClosedFormIsTheEnginesCentralDifferences) {
  std::mt19937_64 engine(3);
  std::normal_distribution<double> noise(0.0, 2e-5);
  for (const int a : {0, 1, 2}) {
    for (const int case_of_peak : {0, 1, 2, 3}) {
      const Eigen::Index n = 400;
      Eigen::MatrixXd y = Eigen::MatrixXd::Constant(n, 3, 0.0);
      for (Eigen::Index r = 0; r < n; ++r)
        y(r, a) = 8.6 + 1.66 * std::cos(2 * 3.14159265358979323846 * double(r) / double(n)) +
                  noise(engine);
      Eigen::Index top = 0, bottom = 0;
      y.col(a).maxCoeff(&top);
      y.col(a).minCoeff(&bottom);
      const Eigen::Index beside = (top + 7) % n, beside_bottom = (bottom + 5) % n;
      if (case_of_peak == 1) y(beside, a) = y(top, a);  // two equal maxima
      if (case_of_peak == 2) {
        y(beside, a) = y(top, a) - 3e-6;  // a neighbour within the step h of the peak
        y(beside_bottom, a) = y(bottom, a) + 4e-6;
      }
      if (case_of_peak == 3) y(beside_bottom, a) = y(bottom, a);  // two equal minima
      const Eigen::MatrixXd want = central_differences(y, a);
      const Eigen::MatrixXd got = paper_constants_output_jacobian(y, a);
      ASSERT_EQ(got.rows(), want.rows());
      ASSERT_EQ(got.cols(), want.cols());
      for (Eigen::Index c = 0; c < got.cols(); ++c) {
        // The mean's difference carries the rounding of a sum over every point.
        EXPECT_NEAR(got(0, c), want(0, c), 1e-6 / double(n)) << "channel " << a << " column " << c;
        EXPECT_NEAR(got(1, c), want(1, c), 1e-8)
            << "channel " << a << ", case " << case_of_peak << ", column " << c;
      }
      // A flat peak's sensitivity spreads over the points within the step, as the differences
      // spread it: more than the two extremes carry one.
      if (case_of_peak == 2) {
        int carrying = 0;
        for (Eigen::Index c = 0; c < got.cols(); ++c) carrying += got(1, c) != 0 ? 1 : 0;
        EXPECT_GT(carrying, 2);
      }
    }
  }
}

}  // namespace
}  // namespace calbench::calibration::detail
