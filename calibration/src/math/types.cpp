#include "calbench/calibration/types.hpp"

#include <cctype>
#include <cmath>
#include <map>
#include <tuple>

namespace calbench::calibration {

char name_of(Axis axis) { return "XYZ"[index_of(axis)]; }

std::optional<Axis> axis_from_name(std::string_view name) {
  if (name.size() != 1) return std::nullopt;
  switch (std::toupper(static_cast<unsigned char>(name[0]))) {
    case 'X':
      return Axis::x;
    case 'Y':
      return Axis::y;
    case 'Z':
      return Axis::z;
    default:
      return std::nullopt;
  }
}

bool is_overload(double value) { return std::fabs(value) >= overload_threshold; }

bool Position::has_all_outputs() const {
  return has_output(Axis::x) && has_output(Axis::y) && has_output(Axis::z);
}

std::size_t Position::reading_count() const {
  std::size_t most = 0;
  for (const ChannelStats& c : channel) most = std::max(most, c.count);
  return most;
}

namespace {

std::string where(const Reading& r) {
  return r.source_line ? "line " + std::to_string(r.source_line) : std::string("a reading");
}

void check_finite(const Reading& r) {
  static constexpr const char* channel_names[] = {"u_x", "u_y", "u_z"};
  for (int c = 0; c < 3; ++c) {
    const auto& v = r.output[c];
    const std::string name = channel_names[c];
    const auto& n = r.samples[std::size_t(c)];
    const auto& sd = r.output_sd_v[std::size_t(c)];
    if (!v) {
      if (n || sd)
        throw CalibrationError(where(r) + ": " + name +
                               (sd ? "'s standard deviation" : "'s samples") + " given without " +
                               name);
      continue;
    }
    if (std::isnan(*v) || std::isinf(*v))
      throw CalibrationError(where(r) + ": " + name + " is not a finite number");
    if (is_overload(*v))
      throw CalibrationError(where(r) + ": " + name +
                             " is an overload reading (9.9E37: the meter was above range)");
    if (n && *n == 0)
      throw CalibrationError(where(r) + ": " + name +
                             " is the mean of 0 samples: a row holds at least one");
    if (sd) {
      if (!std::isfinite(*sd) || *sd < 0)
        throw CalibrationError(where(r) + ": " + name +
                               "'s standard deviation is not a finite number >= 0");
      if (n.value_or(1) < 2)
        throw CalibrationError(where(r) + ": " + name +
                               " has a standard deviation but fewer than 2 samples");
    }
  }
  if (r.angle_deg && !std::isfinite(*r.angle_deg))
    throw CalibrationError(where(r) + ": angle_deg is not a finite number");
  if (r.specific_force_g)
    for (double f : *r.specific_force_g)
      if (!std::isfinite(f)) throw CalibrationError(where(r) + ": specific force is not finite");
}

// Count, mean and sum of squared deviations, merged group by group (Chan, Golub and LeVeque):
// a row that is the mean m of n samples with standard deviation s is the group (n, m, (n-1) s^2),
// a single reading the group (1, x, 0). Merging adds the spread between the groups' means, and
// stays stable for volts sitting on an 8 V offset.
struct Accumulator {
  std::size_t n = 0;
  double mean = 0;
  double m2 = 0;
  bool scatter_known = true;  // false once a group of n >= 2 came without its scatter
  void add(std::size_t count, double group_mean, std::optional<double> group_sd) {
    if (count >= 2 && !group_sd) scatter_known = false;
    const double group_m2 = group_sd ? double(count - 1) * *group_sd * *group_sd : 0.0;
    const double total = double(n + count);
    const double d = group_mean - mean;
    mean += d * double(count) / total;
    m2 += group_m2 + d * d * double(n) * double(count) / total;
    n += count;
  }
};

}  // namespace

std::vector<Position> group_positions(std::span<const Reading> readings) {
  using Key = std::tuple<int, int, double, double, double, double>;
  std::map<Key, std::size_t> index;
  std::vector<Position> positions;
  std::vector<std::array<Accumulator, 3>> sums;
  // At most one position per row, and exactly one for the daemon's readings.csv (a row per
  // position): the vector the calibration keeps is allocated once, at its size, not doubled.
  positions.reserve(readings.size());
  sums.reserve(readings.size());

  for (std::size_t i = 0; i < readings.size(); ++i) {
    const Reading& r = readings[i];
    check_finite(r);
    const bool keyed = r.axis_under_test && (r.angle_deg || r.specific_force_g);
    std::size_t slot;
    if (keyed) {
      const Vector3 f = r.specific_force_g.value_or(Vector3{0, 0, 0});
      const Key key{index_of(*r.axis_under_test),
                    r.specific_force_g ? 1 : 0,
                    r.angle_deg.value_or(0.0),
                    f[0],
                    f[1],
                    f[2]};
      const auto [it, inserted] = index.try_emplace(key, positions.size());
      slot = it->second;
      if (inserted) {
        positions.push_back(
            {r.axis_under_test, r.angle_deg, r.specific_force_g, {}, r.source_line});
        sums.emplace_back();
      }
    } else {
      slot = positions.size();
      positions.push_back({r.axis_under_test, r.angle_deg, r.specific_force_g, {}, r.source_line});
      sums.emplace_back();
    }
    for (std::size_t c = 0; c < 3; ++c)
      if (r.output[c]) sums[slot][c].add(r.samples[c].value_or(1), *r.output[c], r.output_sd_v[c]);
  }

  for (std::size_t p = 0; p < positions.size(); ++p) {
    for (int c = 0; c < 3; ++c) {
      const Accumulator& a = sums[p][c];
      ChannelStats& s = positions[p].channel[c];
      s.count = a.n;
      if (a.n > 0) s.mean = a.mean;
      if (a.n > 1 && a.scatter_known) s.std_dev = std::sqrt(a.m2 / static_cast<double>(a.n - 1));
    }
  }
  // Rows repeating positions left capacity unused: give it back (a no-op at one row each).
  positions.shrink_to_fit();
  return positions;
}

}  // namespace calbench::calibration
