// The E_n number and the weighted drift line, against cases computed by hand.
#include <gtest/gtest.h>

#include <cmath>
#include <limits>
#include <vector>

#include "calbench/calibration/drift.hpp"

namespace {

using calbench::calibration::agreement;
using calbench::calibration::DatedValue;
using calbench::calibration::drift_per_year;
using calbench::calibration::seconds_per_year;

constexpr double year_s = seconds_per_year;
// An epoch far from zero (2026-12-24T00:00:00Z), as the history gives it.
constexpr double epoch_s = 1'798'070'400.0;

TEST(Agreement, IsTheDifferenceOverTheCombinedExpandedUncertainty) {
  // (10.0 - 9.6) / sqrt(0.3^2 + 0.4^2) = 0.4 / 0.5
  const auto a = agreement(10.0, 0.3, 9.6, 0.4);
  ASSERT_TRUE(a.en);
  EXPECT_NEAR(*a.en, 0.8, 1e-12);
  EXPECT_TRUE(a.agrees);
  EXPECT_EQ(a.not_determined, "");
}

TEST(Agreement, KeepsTheSignOfLatestMinusPrevious) {
  const auto a = agreement(9.6, 0.3, 10.0, 0.4);
  ASSERT_TRUE(a.en);
  EXPECT_NEAR(*a.en, -0.8, 1e-12);
  EXPECT_TRUE(a.agrees);
}

TEST(Agreement, AgreesUpToAndIncludingOne) {
  // 5 / sqrt(3^2 + 4^2) = 1 exactly.
  const auto at_one = agreement(5.0, 3.0, 0.0, 4.0);
  ASSERT_TRUE(at_one.en);
  EXPECT_EQ(*at_one.en, 1.0);
  EXPECT_TRUE(at_one.agrees);
  // 1 / sqrt(0.3^2 + 0.4^2) = 2.
  const auto apart = agreement(1.0, 0.3, 0.0, 0.4);
  ASSERT_TRUE(apart.en);
  EXPECT_NEAR(*apart.en, 2.0, 1e-12);
  EXPECT_FALSE(apart.agrees);
  const auto below = agreement(-1.0, 0.3, 0.0, 0.4);
  EXPECT_NEAR(*below.en, -2.0, 1e-12);
  EXPECT_FALSE(below.agrees);
}

TEST(Agreement, OneZeroUncertaintyIsEnough) {
  const auto a = agreement(2.0, 0.0, 1.0, 0.5);
  ASSERT_TRUE(a.en);
  EXPECT_NEAR(*a.en, 2.0, 1e-12);
}

TEST(Agreement, IsNotDeterminedWithoutAnyUncertaintyOrWithBadInput) {
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const auto zero = agreement(1.0, 0.0, 1.0, 0.0);
  EXPECT_FALSE(zero.en);
  EXPECT_FALSE(zero.agrees);
  EXPECT_EQ(zero.not_determined, "both expanded uncertainties U are zero");
  EXPECT_FALSE(agreement(1.0, -0.1, 1.0, 0.2).en);
  EXPECT_FALSE(agreement(1.0, nan, 1.0, 0.2).en);
  EXPECT_FALSE(agreement(nan, 0.1, 1.0, 0.2).en);
  EXPECT_NE(agreement(nan, 0.1, 1.0, 0.2).not_determined, "");
}

TEST(Drift, TwoPointsAYearApart) {
  // 1.0 -> 1.2 in one year, u = 0.1 each: slope 0.2/yr, u = sqrt(0.1^2 + 0.1^2) / 1 yr.
  const std::vector<DatedValue> h{{epoch_s, 1.0, 0.1}, {epoch_s + year_s, 1.2, 0.1}};
  const auto d = drift_per_year(h);
  ASSERT_TRUE(d.per_year) << d.not_determined;
  EXPECT_NEAR(*d.per_year, 0.2, 1e-12);
  EXPECT_NEAR(*d.u_per_year, std::sqrt(0.02), 1e-12);
  EXPECT_FALSE(d.reduced_chi_square);  // no degree of freedom left
  EXPECT_EQ(d.points, 2u);
  EXPECT_NEAR(d.span_years, 1.0, 1e-12);
}

TEST(Drift, ThreePointsWeightedByOneOverUSquared) {
  // t = 0, 1, 2 yr; y = 0, 1, 4; u = 1, 1, 0.5 (w = 1, 1, 4). By hand: S = 6, Sx = 9, Sy = 17,
  // Sxx = 17, Sxy = 33, D = S Sxx - Sx^2 = 21: slope = (S Sxy - Sx Sy) / D = 45/21,
  // var = S / D = 6/21, intercept = (Sxx Sy - Sx Sxy) / D = -8/21, chi-square = 16/21 on 1 dof.
  const std::vector<DatedValue> h{
      {epoch_s, 0.0, 1.0}, {epoch_s + year_s, 1.0, 1.0}, {epoch_s + 2 * year_s, 4.0, 0.5}};
  const auto d = drift_per_year(h);
  ASSERT_TRUE(d.per_year) << d.not_determined;
  EXPECT_NEAR(*d.per_year, 45.0 / 21.0, 1e-12);
  EXPECT_NEAR(*d.u_per_year, std::sqrt(6.0 / 21.0), 1e-12);
  ASSERT_TRUE(d.reduced_chi_square);
  EXPECT_NEAR(*d.reduced_chi_square, 16.0 / 21.0, 1e-12);
  EXPECT_EQ(d.points, 3u);
  EXPECT_NEAR(d.span_years, 2.0, 1e-12);
}

TEST(Drift, IsInTheValuesUnitPerYearWhateverTheSpacing) {
  // Exactly on a line of -3e-4 per year, sampled at half a year and 90 days: chi-square 0, the
  // order of the points does not matter.
  const double slope = -3e-4;
  const auto at = [&](double t_years) {
    return DatedValue{epoch_s + t_years * year_s, 0.5 + slope * t_years, 1e-5};
  };
  const std::vector<DatedValue> h{at(0.5), at(0.0), at(90.0 / 365.25)};
  const auto d = drift_per_year(h);
  ASSERT_TRUE(d.per_year) << d.not_determined;
  EXPECT_NEAR(*d.per_year, slope, 1e-12);
  EXPECT_NEAR(*d.reduced_chi_square, 0.0, 1e-9);
  EXPECT_NEAR(d.span_years, 0.5, 1e-12);
}

TEST(Drift, ALargerUncertaintyWeighsLess) {
  // Two points agree on a zero slope; a third far off with a huge u barely moves it.
  const std::vector<DatedValue> h{
      {epoch_s, 1.0, 0.01}, {epoch_s + year_s, 1.0, 0.01}, {epoch_s + 2 * year_s, 2.0, 100.0}};
  const auto d = drift_per_year(h);
  ASSERT_TRUE(d.per_year);
  EXPECT_LT(std::abs(*d.per_year), 1e-7);
}

TEST(Drift, IsNotDeterminedFromFewerThanTwoPoints) {
  const std::vector<DatedValue> none;
  EXPECT_FALSE(drift_per_year(none).per_year);
  EXPECT_EQ(drift_per_year(none).not_determined,
            "a drift needs at least 2 calibrations, there are 0");
  const std::vector<DatedValue> one{{epoch_s, 1.0, 0.1}};
  const auto d = drift_per_year(one);
  EXPECT_FALSE(d.per_year);
  EXPECT_FALSE(d.u_per_year);
  EXPECT_EQ(d.points, 1u);
  EXPECT_EQ(d.not_determined, "a drift needs at least 2 calibrations, there is 1");
}

TEST(Drift, IsNotDeterminedWithAZeroOrMissingUncertainty) {
  const std::vector<DatedValue> zero_u{{epoch_s, 1.0, 0.1}, {epoch_s + year_s, 1.2, 0.0}};
  const auto d = drift_per_year(zero_u);
  EXPECT_FALSE(d.per_year);
  EXPECT_EQ(d.not_determined,
            "calibration 2 has no positive standard uncertainty u (its weight 1/u^2 does not "
            "exist)");
  const std::vector<DatedValue> nan_u{{epoch_s, 1.0, std::numeric_limits<double>::quiet_NaN()},
                                      {epoch_s + year_s, 1.2, 0.1}};
  EXPECT_EQ(drift_per_year(nan_u).not_determined.rfind("calibration 1 ", 0), 0u);
  const std::vector<DatedValue> negative_u{{epoch_s, 1.0, 0.1}, {epoch_s + year_s, 1.2, -0.1}};
  EXPECT_FALSE(drift_per_year(negative_u).per_year);
}

TEST(Drift, IsNotDeterminedWithoutATimeSpan) {
  const std::vector<DatedValue> same_time{{epoch_s, 1.0, 0.1}, {epoch_s, 1.2, 0.1}};
  const auto d = drift_per_year(same_time);
  EXPECT_FALSE(d.per_year);
  EXPECT_NE(d.not_determined.find("same time"), std::string::npos);
}

}  // namespace
