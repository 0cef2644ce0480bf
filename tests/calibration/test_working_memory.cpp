// Where the working memory of group_positions and calibrate was cut, what could have changed:
// calibrate() runs the norm fit first (its working memory then does not add to the other
// methods' results) but reports it where it always was, last; group_positions finds positions
// by an open-addressing table instead of a std::map and pools in the positions themselves.
#include <gtest/gtest.h>

#include <bit>
#include <cmath>
#include <map>
#include <random>
#include <tuple>

#include "calbench/calibration/calibrate.hpp"
#include "calbench/calibration/paper_example.hpp"
#include "synthetic.hpp"

namespace calbench::calibration {
namespace {

std::vector<Position> one_plane_positions() {
  const SensorModel sensor = paper_multisensor();
  std::vector<Reading> readings;
  for (double a : testing::equal_steps_deg(36)) {
    Reading r;
    r.axis_under_test = Axis::x;
    r.angle_deg = a;
    r.specific_force_g = paper_example_force_g(Axis::x, a);
    for (Axis c : all_axes)
      r.output[index_of(c)] = sensor.noiseless_output_v(c, *r.specific_force_g);
    readings.push_back(r);
  }
  return group_positions(readings);
}

// The grouping group_positions had: a std::map index and a separate array of sums.
std::vector<Position> map_grouping(const std::vector<Reading>& readings) {
  struct Sums {
    std::size_t n = 0;
    double mean = 0, m2 = 0;
    bool scatter_known = true;
  };
  using Key = std::tuple<int, int, double, double, double, double>;
  std::map<Key, std::size_t> index;
  std::vector<Position> positions;
  std::vector<std::array<Sums, 3>> sums;
  for (const Reading& r : readings) {
    std::size_t slot = positions.size();
    if (r.axis_under_test && (r.angle_deg || r.specific_force_g)) {
      const Vector3 f = r.specific_force_g.value_or(Vector3{0, 0, 0});
      const Key key{index_of(*r.axis_under_test),
                    r.specific_force_g ? 1 : 0,
                    r.angle_deg.value_or(0.0),
                    f[0],
                    f[1],
                    f[2]};
      slot = index.try_emplace(key, positions.size()).first->second;
    }
    if (slot == positions.size()) {
      positions.push_back({r.axis_under_test, r.angle_deg, r.specific_force_g, {}, r.source_line});
      sums.emplace_back();
    }
    for (std::size_t c = 0; c < 3; ++c) {
      if (!r.output[c]) continue;
      Sums& a = sums[slot][c];
      const std::size_t count = r.samples[c].value_or(1);
      const auto& sd = r.output_sd_v[c];
      if (count >= 2 && !sd) a.scatter_known = false;
      const double group_m2 = sd ? double(count - 1) * *sd * *sd : 0.0;
      const double total = double(a.n + count);
      const double d = *r.output[c] - a.mean;
      a.mean += d * double(count) / total;
      a.m2 += group_m2 + d * d * double(a.n) * double(count) / total;
      a.n += count;
    }
  }
  for (std::size_t p = 0; p < positions.size(); ++p)
    for (std::size_t c = 0; c < 3; ++c) {
      const Sums& a = sums[p][c];
      ChannelStats& s = positions[p].channel[c];
      s.count = a.n;
      if (a.n > 0) s.mean = a.mean;
      if (a.n > 1 && a.scatter_known) s.std_dev = std::sqrt(a.m2 / double(a.n - 1));
    }
  return positions;
}

// Bit for bit, NaN equal to NaN.
bool same(double a, double b) {
  return std::bit_cast<std::uint64_t>(a) == std::bit_cast<std::uint64_t>(b) ||
         (std::isnan(a) && std::isnan(b));
}

// 4000 rows over about 700 keys, repeats far apart and in any order: angle-keyed and
// force-keyed positions with the same numbers (distinct), 0.0 and -0.0 (one position), rows
// with no key (a position each), channels missing, sample means with and without scatter.
std::vector<Reading> interleaved_readings() {
  std::mt19937_64 random(17);
  const auto pick = [&](int n) { return int(random() % std::uint64_t(n)); };
  std::vector<Reading> readings;
  for (int i = 0; i < 4000; ++i) {
    Reading r;
    const int kind = pick(20);
    if (kind > 0) r.axis_under_test = all_axes[std::size_t(pick(3))];
    const double angle = pick(10) == 0 ? -0.0 : 7.5 * pick(120);
    if (kind % 2 == 0)
      r.specific_force_g = Vector3{std::cos(angle), std::sin(angle), pick(2) ? 0.0 : -0.0};
    else if (kind != 1)
      r.angle_deg = angle;
    for (std::size_t c = 0; c < 3; ++c) {
      if (pick(7) == 0) continue;
      r.output[c] = 8.58 + 1e-3 * double(pick(1000));
      if (pick(2) == 0) {
        r.samples[c] = std::size_t(1 + pick(9));
        if (*r.samples[c] >= 2 && pick(4) != 0) r.output_sd_v[c] = 1e-4 * double(1 + pick(50));
      }
    }
    r.source_line = std::size_t(i + 2);
    readings.push_back(r);
  }
  return readings;
}

void expect_same_positions(const std::vector<Position>& got,
                           const std::vector<Position>& expected) {
  ASSERT_EQ(got.size(), expected.size());
  for (std::size_t p = 0; p < got.size(); ++p) {
    EXPECT_EQ(got[p].axis_under_test, expected[p].axis_under_test) << p;
    EXPECT_EQ(got[p].angle_deg.has_value(), expected[p].angle_deg.has_value()) << p;
    if (got[p].angle_deg && expected[p].angle_deg) {
      EXPECT_TRUE(same(*got[p].angle_deg, *expected[p].angle_deg)) << p;
    }
    EXPECT_EQ(got[p].specific_force_g, expected[p].specific_force_g) << p;
    EXPECT_EQ(got[p].first_line, expected[p].first_line) << p;
    for (std::size_t c = 0; c < 3; ++c) {
      EXPECT_EQ(got[p].channel[c].count, expected[p].channel[c].count) << p << " " << c;
      EXPECT_TRUE(same(got[p].channel[c].mean, expected[p].channel[c].mean)) << p << " " << c;
      EXPECT_TRUE(same(got[p].channel[c].std_dev, expected[p].channel[c].std_dev))
          << p << " " << c << ": " << got[p].channel[c].std_dev << " against "
          << expected[p].channel[c].std_dev;
    }
  }
}

TEST(GroupPositions, GroupsAndPoolsAsTheMapIndexDidOnInterleavedRepeats) {
  const std::vector<Reading> readings = interleaved_readings();
  const std::vector<Position> expected = map_grouping(readings);
  const std::vector<Position> got = group_positions(readings);
  EXPECT_GT(expected.size(), 500u);
  EXPECT_LT(expected.size(), 2000u);
  expect_same_positions(got, expected);
}

// The daemon keeps a run's rows packed (issue 10, peak RSS): every value comes back bit for
// bit (-0.0, the absent ones absent), the rows group as the readings do, in half the bytes.
TEST(PackedReading, GivesEveryReadingBackBitForBitAndGroupsAsTheReadingsDo) {
  const std::vector<Reading> readings = interleaved_readings();
  std::vector<PackedReading> packed;
  for (const Reading& r : readings) packed.emplace_back(r);
  const auto same_optional = [](const std::optional<double>& a, const std::optional<double>& b) {
    return a.has_value() == b.has_value() && (!a || same(*a, *b));
  };
  for (std::size_t i = 0; i < readings.size(); ++i) {
    const Reading& r = readings[i];
    const Reading back = packed[i].reading();
    EXPECT_EQ(back.axis_under_test, r.axis_under_test) << i;
    EXPECT_TRUE(same_optional(back.angle_deg, r.angle_deg)) << i;
    EXPECT_EQ(back.specific_force_g.has_value(), r.specific_force_g.has_value()) << i;
    if (back.specific_force_g && r.specific_force_g) {
      for (std::size_t c = 0; c < 3; ++c) {
        EXPECT_TRUE(same((*back.specific_force_g)[c], (*r.specific_force_g)[c])) << i;
      }
    }
    for (std::size_t c = 0; c < 3; ++c) {
      EXPECT_TRUE(same_optional(back.output[c], r.output[c])) << i << " " << c;
      EXPECT_EQ(back.samples[c], r.samples[c]) << i << " " << c;
      EXPECT_TRUE(same_optional(back.output_sd_v[c], r.output_sd_v[c])) << i << " " << c;
    }
    EXPECT_EQ(back.source_line, r.source_line) << i;
  }
  expect_same_positions(group_positions(packed), group_positions(readings));
  EXPECT_LE(sizeof(PackedReading), sizeof(Reading) / 2);

  Reading too_many;
  too_many.output[0] = 1.0;
  too_many.samples[0] = std::size_t(1) << 32;
  EXPECT_THROW(PackedReading{too_many}, std::out_of_range);
  // The widest that fits comes back whole; one more does not fit, for counts and lines alike.
  Reading widest = too_many;
  widest.samples[0] = UINT32_MAX;
  widest.source_line = UINT32_MAX;
  const Reading widest_back = PackedReading(widest).reading();
  EXPECT_EQ(widest_back.samples[0], std::size_t(UINT32_MAX));
  EXPECT_EQ(widest_back.source_line, std::size_t(UINT32_MAX));
  Reading far_line = widest;
  far_line.source_line = std::size_t(1) << 32;
  EXPECT_THROW(PackedReading{far_line}, std::out_of_range);
}

TEST(CalibrateOrder, NormFailureIsListedLastAfterTheMatrixModel) {
  const auto positions = one_plane_positions();
  const CalibrationResult all = calibrate(positions, Method::all);
  ASSERT_TRUE(all.axes[0] && all.axes[0]->tumble);
  ASSERT_EQ(all.not_computed.size(), 2u);
  EXPECT_EQ(all.not_computed[0].what, "matrix");
  EXPECT_EQ(all.not_computed[1].what, "norm");
  try {
    fit_norm(positions);
    FAIL() << "one plane determines no norm model";
  } catch (const CalibrationError& e) {
    EXPECT_EQ(all.not_computed[1].reason, e.what());
  }
  EXPECT_THROW(calibrate(positions, Method::norm), CalibrationError);
}

TEST(CalibrateOrder, NormResultIsTheNormFit) {
  const auto positions =
      group_positions(testing::three_plane_readings(testing::k2_sensor(), 1e-4, 1, 21));
  const CalibrationResult all = calibrate(positions, Method::all);
  ASSERT_TRUE(all.norm && all.matrix && all.matrix_extended);
  EXPECT_TRUE(all.not_computed.empty());
  const NormFit alone = fit_norm(positions);
  EXPECT_EQ(all.norm->iterations, alone.iterations);
  EXPECT_EQ(all.norm->residual_rms_g, alone.residual_rms_g);
  for (int c = 0; c < 3; ++c) {
    EXPECT_EQ(all.norm->scale_per_g[c], alone.scale_per_g[c]);
    EXPECT_EQ(all.norm->bias[c], alone.bias[c]);
  }
}

}  // namespace
}  // namespace calbench::calibration
