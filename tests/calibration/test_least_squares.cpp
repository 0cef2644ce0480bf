// The rank test the fits decide their terms by: singular values from an in-place QR's R factor
// must give what JacobiSVD of the whole tall design gave, and the same decisions at 1e-8.
#include <gtest/gtest.h>

#include <Eigen/Dense>
#include <cmath>
#include <limits>

#include "../../calibration/src/math/least_squares.hpp"

namespace calbench::calibration::detail {
namespace {

constexpr double eps = std::numeric_limits<double>::epsilon();

// The formula column_conditioning had: unit-norm columns, JacobiSVD of the tall matrix.
double jacobi_conditioning(const Eigen::MatrixXd& design) {
  Eigen::MatrixXd normalized = design;
  for (Eigen::Index j = 0; j < normalized.cols(); ++j)
    normalized.col(j) /= normalized.col(j).norm();
  const Eigen::JacobiSVD<Eigen::MatrixXd> svd(normalized);
  const auto& s = svd.singularValues();
  return s(s.size() - 1) / s(0);
}

// rows x cols with the given singular values: U diag(s) V^T, U and V orthonormal from the QR of
// reproducible pseudo-random matrices.
Eigen::MatrixXd with_singular_values(Eigen::Index rows, const Eigen::VectorXd& s, unsigned seed) {
  std::srand(seed);
  const Eigen::Index cols = s.size();
  const Eigen::MatrixXd u =
      Eigen::HouseholderQR<Eigen::MatrixXd>(Eigen::MatrixXd::Random(rows, cols)).householderQ() *
      Eigen::MatrixXd::Identity(rows, cols);
  const Eigen::MatrixXd v =
      Eigen::HouseholderQR<Eigen::MatrixXd>(Eigen::MatrixXd::Random(cols, cols)).householderQ();
  return u * s.asDiagonal() * v.transpose();
}

TEST(SingularValuesInPlace, TallAndWideMatchJacobiSvd) {
  std::srand(3);
  for (const auto& [rows, cols] : {std::pair{3240, 10}, {1080, 7}, {9, 9}, {9, 10}, {2, 5}}) {
    const Eigen::MatrixXd a = Eigen::MatrixXd::Random(rows, cols) * 37.5;
    const Eigen::VectorXd expected = Eigen::JacobiSVD<Eigen::MatrixXd>(a).singularValues();
    Eigen::MatrixXd work = a;
    const Eigen::VectorXd s = singular_values_in_place(work);
    ASSERT_EQ(s.size(), expected.size()) << rows << " x " << cols;
    for (Eigen::Index i = 0; i < s.size(); ++i)
      EXPECT_NEAR(s(i), expected(i), 64 * eps * expected(0)) << rows << " x " << cols << " #" << i;
  }
}

TEST(SingularValuesInPlace, ZeroAndNonFinite) {
  Eigen::MatrixXd zero = Eigen::MatrixXd::Zero(20, 3);
  EXPECT_EQ(singular_values_in_place(zero), Eigen::VectorXd::Zero(3));
  Eigen::MatrixXd bad = Eigen::MatrixXd::Ones(20, 3);
  bad(4, 1) = std::numeric_limits<double>::infinity();
  const Eigen::VectorXd s = singular_values_in_place(bad);
  ASSERT_EQ(s.size(), 3);
  EXPECT_TRUE(std::isnan(s(0)) && std::isnan(s(2)));
}

TEST(ColumnConditioning, WellConditionedDesignsAgreeWithJacobiSvdOfTheTallMatrix) {
  std::srand(11);
  for (Eigen::Index cols = 1; cols <= 10; ++cols) {
    // Columns of very different scales, as 1 and f_x f_y are: the normalisation evens them.
    Eigen::MatrixXd x = Eigen::MatrixXd::Random(3240, cols);
    for (Eigen::Index j = 0; j < cols; ++j) x.col(j) *= std::pow(10.0, double(j % 4) - 2);
    const double expected = jacobi_conditioning(x);
    const double got = column_conditioning(x);
    EXPECT_GT(expected, 0.5);
    EXPECT_NEAR(got, expected, 64 * eps * expected) << cols << " columns";
  }
}

// Near the rank tolerance: the Jacobi SVD of the triangular factor resolves the smallest singular
// value to a few ulp of itself, as JacobiSVD of the tall matrix did (a normal-matrix method
// would lose it: (1e-8)^2 is below eps), so each side of 1e-8 is decided as before. Measured:
// within 8 ulp relative at ratios from 3e-6 to 1e-13, 18 ulp on well-conditioned designs.
TEST(ColumnConditioning, IllConditionedDesignsDecideAsJacobiSvdAtTheRankTolerance) {
  int below = 0, above = 0;
  for (const double ratio : {3e-6, 1.2e-8, 1.01e-8, 0.99e-8, 0.8e-8, 1e-10, 1e-13}) {
    for (unsigned seed = 1; seed <= 4; ++seed) {
      Eigen::VectorXd s(6);
      s << 1.0, 0.7, 0.3, 0.1, 0.02, ratio;
      const Eigen::MatrixXd x = with_singular_values(1080, s, seed);
      const double expected = jacobi_conditioning(x);
      const double got = column_conditioning(x);
      EXPECT_NEAR(got / expected, 1.0, 32 * eps) << "ratio " << ratio << " seed " << seed;
      EXPECT_EQ(got > rank_tolerance, expected > rank_tolerance)
          << "ratio " << ratio << " seed " << seed << ": " << got << " against " << expected;
      (expected > rank_tolerance ? above : below) += 1;
    }
  }
  // Both sides were tried (normalising the columns moves the ratio, but not across a decade).
  EXPECT_GE(above, 8);
  EXPECT_GE(below, 8);
}

TEST(ColumnConditioning, DependentColumnsAreBelowTheTolerance) {
  std::srand(5);
  Eigen::MatrixXd x = Eigen::MatrixXd::Random(500, 4);
  x.col(3) = 2 * x.col(0) - 0.5 * x.col(2);
  EXPECT_LT(column_conditioning(x), 1e-14);
  EXPECT_EQ(column_conditioning(Eigen::MatrixXd::Zero(10, 2)), 0.0);  // a zero column
  EXPECT_EQ(column_conditioning(Eigen::MatrixXd::Ones(2, 3)), 0.0);   // fewer rows than columns
  EXPECT_EQ(column_conditioning(Eigen::MatrixXd::Ones(10, 1)), 1.0);
}

}  // namespace
}  // namespace calbench::calibration::detail
