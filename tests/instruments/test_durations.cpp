// Durations from configuration values (issue 9 §1: a meter timeout_s of 1e308 or 1e-9 became
// a 0 s timeout) and durations in messages (issue 9 §2: "within 2.000000 s").
#include <gtest/gtest.h>

#include <limits>

#include "calbench/instruments/durations.hpp"

namespace ci = calbench::instruments;

TEST(Durations, TimeoutsAreClampedToOneMillisecondAndOneHour) {
  EXPECT_EQ(ci::timeout_from_seconds(1e-9, "t").count(), 1);
  EXPECT_EQ(ci::timeout_from_seconds(1e308, "t").count(), 3600 * 1000);
  EXPECT_EQ(ci::timeout_from_seconds(std::numeric_limits<double>::infinity(), "t").count(),
            3600 * 1000);
  EXPECT_EQ(ci::timeout_from_seconds(0.5, "t").count(), 500);
  EXPECT_EQ(ci::timeout_from_seconds(2.0004, "t").count(), 2000);
  for (const double bad : {0.0, -1.0, std::numeric_limits<double>::quiet_NaN()}) {
    try {
      (void)ci::timeout_from_seconds(bad, "meter dmm-x timeout_s");
      ADD_FAILURE() << bad;
    } catch (const std::invalid_argument& e) {
      EXPECT_STREQ(e.what(), "meter dmm-x timeout_s must be a positive number of seconds");
    }
  }
}

TEST(Durations, AsPeopleReadThem) {
  EXPECT_EQ(ci::human_duration(2.0), "2 s");
  EXPECT_EQ(ci::human_duration(2.000000), "2 s");
  EXPECT_EQ(ci::human_duration(0.15), "150 ms");
  EXPECT_EQ(ci::human_duration(2.5), "2.5 s");
  EXPECT_EQ(ci::human_duration(1.0006), "1 s");
  EXPECT_EQ(ci::human_duration(0.00125), "1.25 ms");
  EXPECT_EQ(ci::human_duration(0.85), "850 ms");
  EXPECT_EQ(ci::human_duration(12.345), "12.3 s");
  EXPECT_EQ(ci::human_duration(120.0), "120 s");
  EXPECT_EQ(ci::human_duration(900.0), "15 min");
  EXPECT_EQ(ci::human_duration(7200.0), "2 h");
  EXPECT_EQ(ci::human_duration(0.0), "0 s");
  EXPECT_EQ(ci::human_duration(std::chrono::milliseconds(300)), "300 ms");
}
