#include "calbench/calibration/types.hpp"

#include <algorithm>
#include <bit>
#include <cctype>
#include <cmath>
#include <cstdint>
#include <limits>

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
// stays stable for volts sitting on an 8 V offset. The sums are kept in the position's own
// ChannelStats while grouping, so that grouping needs no second per-position array: the sum of
// squared deviations in std_dev (NaN once a group of n >= 2 came without its scatter) until
// finish() makes it the standard deviation.
void add(ChannelStats& s, std::size_t count, double group_mean, std::optional<double> group_sd) {
  if (s.count == 0) s.mean = s.std_dev = 0;
  double& m2 = s.std_dev;
  if (count >= 2 && !group_sd) m2 = std::numeric_limits<double>::quiet_NaN();
  const double group_m2 = group_sd ? double(count - 1) * *group_sd * *group_sd : 0.0;
  const double total = double(s.count + count);
  const double d = group_mean - s.mean;
  s.mean += d * double(count) / total;
  m2 += group_m2 + d * d * double(s.count) * double(count) / total;
  s.count += count;
}

void finish(ChannelStats& s) {
  s.std_dev = s.count > 1 ? std::sqrt(s.std_dev / static_cast<double>(s.count - 1))
                          : std::numeric_limits<double>::quiet_NaN();
}

// What makes rows one position: the axis under test and the angle, or the specific force.
// Compared by value (-0.0 is 0.0), as the std::map this replaced compared them.
struct Key {
  int axis = 0;
  bool has_force = false;
  double angle_deg = 0;
  Vector3 force_g{};
  bool operator==(const Key&) const = default;
};

Key key_of(const std::optional<Axis>& axis, const std::optional<double>& angle_deg,
           const std::optional<Vector3>& force_g) {
  return {axis ? index_of(*axis) : -1, force_g.has_value(), angle_deg.value_or(0.0),
          force_g.value_or(Vector3{0, 0, 0})};
}

std::uint64_t hash_of(const Key& k) {
  std::uint64_t h = std::uint64_t(k.axis + 1) * 2 + (k.has_force ? 1 : 0);
  for (const double v : {k.angle_deg, k.force_g[0], k.force_g[1], k.force_g[2]}) {
    h = (h ^ std::bit_cast<std::uint64_t>(v == 0 ? 0.0 : v)) * 0x9E3779B97F4A7C15ull;
    h ^= h >> 29;
  }
  return h;
}

// The rows reading_at(0..count-1), each a Reading or a reference to one.
template <typename ReadingAt>
std::vector<Position> group(std::size_t count, ReadingAt&& reading_at) {
  std::vector<Position> positions;
  // At most one position per row, and exactly one for the daemon's readings.csv (a row per
  // position): the vector the calibration keeps is allocated once, at its size, not doubled.
  positions.reserve(count);
  // The keyed positions by their key: open addressing over indices into `positions`, a key
  // compared with the position's own fields, so that the index costs a slot per row where a
  // std::map cost a tree node per position. At most half full.
  constexpr std::size_t empty = std::numeric_limits<std::size_t>::max();
  std::vector<std::size_t> index(std::bit_ceil(std::max<std::size_t>(16, 2 * count)), empty);
  const std::size_t mask = index.size() - 1;

  for (std::size_t row = 0; row < count; ++row) {
    const Reading& r = reading_at(row);
    check_finite(r);
    const bool keyed = r.axis_under_test && (r.angle_deg || r.specific_force_g);
    std::size_t slot = positions.size();
    if (keyed) {
      const Key key = key_of(r.axis_under_test, r.angle_deg, r.specific_force_g);
      std::size_t i = hash_of(key) & mask;
      while (index[i] != empty) {
        const Position& p = positions[index[i]];
        if (key_of(p.axis_under_test, p.angle_deg, p.specific_force_g) == key) break;
        i = (i + 1) & mask;
      }
      if (index[i] == empty) index[i] = positions.size();
      slot = index[i];
    }
    if (slot == positions.size())
      positions.push_back({r.axis_under_test, r.angle_deg, r.specific_force_g, {}, r.source_line});
    for (std::size_t c = 0; c < 3; ++c)
      if (r.output[c])
        add(positions[slot].channel[c], r.samples[c].value_or(1), *r.output[c], r.output_sd_v[c]);
  }

  for (Position& p : positions)
    for (ChannelStats& s : p.channel) finish(s);
  // Rows repeating positions left capacity unused: give it back (a no-op at one row each).
  positions.shrink_to_fit();
  return positions;
}

}  // namespace

std::vector<Position> group_positions(std::span<const Reading> readings) {
  return group(readings.size(), [&](std::size_t i) -> const Reading& { return readings[i]; });
}

std::vector<Position> group_positions(std::span<const PackedReading> readings) {
  return group(readings.size(), [&](std::size_t i) { return readings[i].reading(); });
}

namespace {

enum Bit : std::uint16_t {
  output_bit = 0,   // + channel
  samples_bit = 3,  // + channel
  sd_bit = 6,       // + channel
  force_bit = 9,
  angle_bit = 10,
  axis_bit = 11,
};

std::uint32_t narrow(std::size_t value, const char* what) {
  if (value > std::numeric_limits<std::uint32_t>::max())
    throw std::out_of_range(std::string("PackedReading: ") + what + " " + std::to_string(value) +
                            " does not fit in 32 bits");
  return static_cast<std::uint32_t>(value);
}

}  // namespace

PackedReading::PackedReading(const Reading& r) : source_line_(narrow(r.source_line, "line")) {
  const auto set = [&](int bit) { present_ = std::uint16_t(present_ | (1u << bit)); };
  for (std::size_t c = 0; c < 3; ++c) {
    if (r.output[c]) {
      output_[c] = *r.output[c];
      set(output_bit + int(c));
    }
    if (r.samples[c]) {
      samples_[c] = narrow(*r.samples[c], "sample count");
      set(samples_bit + int(c));
    }
    if (r.output_sd_v[c]) {
      output_sd_v_[c] = *r.output_sd_v[c];
      set(sd_bit + int(c));
    }
  }
  if (r.specific_force_g) {
    specific_force_g_ = *r.specific_force_g;
    set(force_bit);
  }
  if (r.angle_deg) {
    angle_deg_ = *r.angle_deg;
    set(angle_bit);
  }
  if (r.axis_under_test) {
    axis_ = std::uint8_t(index_of(*r.axis_under_test));
    set(axis_bit);
  }
}

Reading PackedReading::reading() const {
  const auto has = [&](int bit) { return (present_ >> bit) & 1u; };
  Reading r;
  for (std::size_t c = 0; c < 3; ++c) {
    if (has(output_bit + int(c))) r.output[c] = output_[c];
    if (has(samples_bit + int(c))) r.samples[c] = samples_[c];
    if (has(sd_bit + int(c))) r.output_sd_v[c] = output_sd_v_[c];
  }
  if (has(force_bit)) r.specific_force_g = specific_force_g_;
  if (has(angle_bit)) r.angle_deg = angle_deg_;
  if (has(axis_bit)) r.axis_under_test = static_cast<Axis>(axis_);
  r.source_line = source_line_;
  return r;
}

}  // namespace calbench::calibration
