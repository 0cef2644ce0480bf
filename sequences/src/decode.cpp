// From a JSON document to the value types, with the checks that need the bench config or the
// 34401A's limits. Reads defensively: a field the schema rejected is skipped here (its error is
// already reported, and a second one about the same field would only add noise).
#include <algorithm>
#include <cctype>
#include <cmath>
#include <optional>
#include <sstream>

#include "calbench/instruments/bench_config.hpp"
#include "internal.hpp"

namespace calbench::sequences::detail {
namespace {

using nlohmann::json;

std::string format_number(double v) {
  std::ostringstream s;
  s << v;
  return s.str();
}

// A count as digits (format_number would write 2.14748e+09).
std::string count_text(double v) {
  std::ostringstream s;
  s.precision(0);
  s << std::fixed << v;
  return s.str();
}

bool close_to(double a, double b) { return std::abs(a - b) <= 1e-9 * std::max(1.0, std::abs(b)); }

template <std::size_t N>
bool one_of(double v, const double (&values)[N]) {
  for (const double allowed : values)
    if (close_to(v, allowed)) return true;
  return false;
}

template <std::size_t N>
std::string list_of(const double (&values)[N]) {
  std::string out;
  for (std::size_t i = 0; i < N; ++i) {
    if (i > 0) out += i + 1 == N ? " or " : ", ";
    out += format_number(values[i]);
  }
  return out;
}

class Decoder {
 public:
  Decoder(const instruments::BenchConfig& bench, std::string_view source,
          std::vector<ValidationError>& errors)
      : bench_(bench), source_(source), errors_(errors) {
    for (const ValidationError& e : errors) schema_error_paths_.push_back(tokens_of(e.pointer));
  }

  Sequence decode(const json& doc) {
    Sequence seq;
    seq.source = std::string(source_);
    if (!doc.is_object()) return seq;
    if (const json* v = string_at(doc, "/name")) seq.name = v->get<std::string>();
    if (const json* m = object_at(doc, "/metadata")) {
      if (const json* v = string_at(*m, "/metadata/operator", "operator"))
        seq.metadata.operator_name = v->get<std::string>();
      if (const json* v = string_at(*m, "/metadata/sensor_serial", "sensor_serial"))
        seq.metadata.sensor_serial = v->get<std::string>();
      if (const json* v = string_at(*m, "/metadata/notes", "notes"))
        seq.metadata.notes = v->get<std::string>();
      if (const json* d = object_at(*m, "/metadata/dut")) seq.metadata.dut = decode_dut(*d);
      if (const json* v = member(*m, "/metadata/equipment_override", nullptr);
          v && v->is_boolean())
        seq.metadata.equipment_override = v->get<bool>();
    }
    if (const json* m = object_at(doc, "/meter")) seq.meter = decode_meter(*m);
    if (const json* m = object_at(doc, "/motion")) seq.motion = decode_motion(*m);
    if (const auto it = doc.find("steps");
        it != doc.end() && it->is_array() && clean_container("/steps")) {
      for (std::size_t i = 0; i < it->size(); ++i) {
        const std::string p = "/steps/" + std::to_string(i);
        if (std::optional<Step> step = decode_step((*it)[i], p)) {
          seq.steps.push_back(*step);
          step_pointers_.push_back(p);
        }
      }
    }
    check_motion(seq);
    check_plan(seq);
    return seq;
  }

 private:
  void fail(const std::string& pointer, std::string reason) {
    errors_.push_back({std::string(source_), pointer, std::move(reason)});
  }

  // No schema error at the pointer, inside it or at one of its parents.
  bool clean(const std::string& pointer) const {
    const std::vector<std::string> path = tokens_of(pointer);
    for (const std::vector<std::string>& e : schema_error_paths_) {
      const std::size_t n = std::min(e.size(), path.size());
      if (std::equal(e.begin(), e.begin() + n, path.begin())) return false;
    }
    return true;
  }
  // A container is usable when it has no schema error of its own or above it; errors inside
  // are the business of its fields.
  bool clean_container(const std::string& pointer) const {
    const std::vector<std::string> path = tokens_of(pointer);
    for (const std::vector<std::string>& e : schema_error_paths_)
      if (e.size() <= path.size() && std::equal(e.begin(), e.end(), path.begin())) return false;
    return true;
  }

  static std::string leaf(const std::string& pointer) {
    return pointer.substr(pointer.rfind('/') + 1);
  }

  // The member `key` (default: the pointer's last token) of `object`, when present, clean and of
  // the right kind.
  const json* member(const json& object, const std::string& pointer, const char* key) const {
    const std::string name = key ? std::string(key) : leaf(pointer);
    const auto it = object.find(name);
    if (it == object.end() || !clean(pointer)) return nullptr;
    return &*it;
  }
  const json* string_at(const json& object, const std::string& pointer,
                        const char* key = nullptr) const {
    const json* v = member(object, pointer, key);
    return v && v->is_string() ? v : nullptr;
  }
  const json* number_at(const json& object, const std::string& pointer,
                        const char* key = nullptr) const {
    const json* v = member(object, pointer, key);
    return v && v->is_number() ? v : nullptr;
  }
  const json* object_at(const json& object, const std::string& pointer) const {
    const auto it = object.find(leaf(pointer));
    return it != object.end() && it->is_object() && clean_container(pointer) ? &*it : nullptr;
  }

  DutReference decode_dut(const json& d) const {
    DutReference dut;
    if (const json* v = string_at(d, "/metadata/dut/serial")) dut.serial = v->get<std::string>();
    if (const json* r = object_at(d, "/metadata/dut/register")) {
      dut.register_unknown = true;
      const auto text = [&](const char* key, std::string& out) {
        if (const json* v = string_at(*r, std::string("/metadata/dut/register/") + key))
          out = v->get<std::string>();
      };
      text("manufacturer", dut.manufacturer);
      text("model", dut.model);
      text("owner", dut.owner);
      text("customer", dut.customer);
      text("notes", dut.notes);
    }
    return dut;
  }

  std::optional<int> count_in(const json& object, const std::string& pointer, int low, int high,
                              const std::string& why) {
    const json* v = number_at(object, pointer);
    if (!v || !v->is_number_integer()) return std::nullopt;
    const long long n = v->get<long long>();
    if (n < low || n > high) {
      fail(pointer, std::to_string(n) + " is outside " + std::to_string(low) + ".." +
                        std::to_string(high) + why);
      return std::nullopt;
    }
    return static_cast<int>(n);
  }

  std::optional<double> positive(const json& object, const std::string& pointer,
                                 bool zero_allowed) {
    const json* v = number_at(object, pointer);
    if (!v) return std::nullopt;
    const double d = v->get<double>();
    if (zero_allowed ? d < 0 : !(d > 0)) {
      fail(pointer, zero_allowed ? "must be >= 0" : "must be > 0");
      return std::nullopt;
    }
    return d;
  }

  MeterSettings decode_meter(const json& m) {
    MeterSettings s;
    bool range_known = true;  // false when range_v is present but unusable
    if (const auto it = m.find("range_v"); it != m.end()) {
      range_known = false;
      if (clean("/meter/range_v") && it->is_number()) {
        const double r = it->get<double>();
        if (one_of(r, dc_ranges_v)) {
          s.range_v = r;
          range_known = true;
        } else {
          fail("/meter/range_v", format_number(r) + " V is not a DC range of the 34401A (" +
                                     list_of(dc_ranges_v) + " V, or \"auto\")");
        }
      } else if (clean("/meter/range_v")) {
        range_known = true;  // "auto"
      }
    }
    if (const json* v = number_at(m, "/meter/resolution_v")) {
      const double r = v->get<double>();
      if (!(r > 0))
        fail("/meter/resolution_v", "must be > 0");
      else if (range_known && !s.range_v)
        fail("/meter/resolution_v",
             "needs a numeric range_v: the 34401A takes a resolution only with a fixed range");
      else if (s.range_v)
        s.resolution_v = r;
    }
    if (const json* v = number_at(m, "/meter/nplc")) {
      const double n = v->get<double>();
      if (one_of(n, nplc_values))
        s.nplc = n;
      else
        fail("/meter/nplc", format_number(n) + " is not an integration time of the 34401A (NPLC " +
                                list_of(nplc_values) + ")");
    }
    if (const auto n = count_in(m, "/meter/samples_per_position", 1, max_readings,
                                " (the 34401A's reading memory holds 512)"))
      s.samples_per_position = *n;
    if (const json* v = string_at(m, "/meter/autozero")) {
      s.autozero = autozero_from_name(v->get<std::string>()).value_or(Autozero::on);
    }
    if (const json* v = number_at(m, "/meter/trigger_delay_s")) {
      const double d = v->get<double>();
      if (d < 0 || d > max_trigger_delay_s)
        fail("/meter/trigger_delay_s",
             format_number(d) + " s is outside 0..3600 s (the 34401A's trigger delay)");
      else
        s.trigger_delay_s = d;
    }
    return s;
  }

  MotionOverrides decode_motion(const json& m) {
    MotionOverrides o;
    o.speed_deg_per_s = positive(m, "/motion/speed_deg_per_s", false);
    o.acceleration_deg_per_s2 = positive(m, "/motion/acceleration_deg_per_s2", false);
    o.settle_s = positive(m, "/motion/settle_s", true);
    o.tolerance_deg = positive(m, "/motion/tolerance_deg", false);
    return o;
  }

  std::string bench_label() const {
    return bench_.name.empty() ? "the bench config " + bench_.source
                               : "the bench \"" + bench_.name + "\"";
  }

  std::string stage_list() const {
    std::string out;
    for (const instruments::StageConfig& s : bench_.stages)
      out += (out.empty() ? "" : ", ") + ("\"" + s.name + "\"");
    return out;
  }

  const instruments::StageConfig* stage(const json& j, const std::string& pointer) {
    if (!j.is_string() || !clean(pointer)) return nullptr;
    const std::string name = j.get<std::string>();
    const instruments::StageConfig* s = bench_.find_stage(name);
    if (!s)
      fail(pointer,
           "no stage \"" + name + "\" on " + bench_label() + " (it has " + stage_list() + ")");
    return s;
  }

  void check_position(const instruments::StageConfig& s, double position_deg,
                      const std::string& pointer) {
    const auto [low, high] = s.soft_limits_deg;
    if (position_deg < low || position_deg > high)
      fail(pointer, format_number(position_deg) + " deg is outside the soft limits [" +
                        format_number(low) + ", " + format_number(high) + "] deg of stage \"" +
                        s.name + "\"");
  }

  std::vector<calibration::Axis> channels(const json& step, const std::string& p) {
    const std::string cp = p + "/channels";
    const auto it = step.find("channels");
    if (it == step.end()) {
      // Omitted: every channel the bench reads (all three on a full bench).
      std::vector<calibration::Axis> all;
      for (const calibration::Axis axis : calibration::all_axes)
        if (bench_.meter_for(axis)) all.push_back(axis);
      return all;
    }
    std::vector<calibration::Axis> out;
    if (!it->is_array() || !clean(cp)) return out;
    for (std::size_t i = 0; i < it->size(); ++i) {
      const std::string name = (*it)[i].get<std::string>();
      const calibration::Axis axis = name == "u_x"   ? calibration::Axis::x
                                     : name == "u_y" ? calibration::Axis::y
                                                     : calibration::Axis::z;
      const std::string q = cp + "/" + std::to_string(i);
      if (std::find(out.begin(), out.end(), axis) != out.end())
        fail(q, "\"" + name + "\" is listed twice");
      else if (!bench_.meter_for(axis))
        fail(q, "no meter reads channel \"" + name + "\" on " + bench_label());
      out.push_back(axis);
    }
    return out;
  }

  std::optional<Step> decode_step(const json& j, const std::string& p) {
    if (!j.is_object() || !clean_container(p)) return std::nullopt;
    const json* type = string_at(j, p + "/type");
    if (!type) return std::nullopt;
    const std::string t = type->get<std::string>();
    if (t == "home") return decode_home(j, p);
    if (t == "move") return decode_move(j, p);
    if (t == "sweep") return decode_sweep(j, p);
    if (t == "dwell") return decode_dwell(j, p);
    if (t == "prompt") {
      PromptStep step;
      if (const json* m = string_at(j, p + "/message")) step.message = m->get<std::string>();
      return step;
    }
    if (t == "park") return decode_park(j, p);
    return std::nullopt;
  }

  HomeStep decode_home(const json& j, const std::string& p) {
    HomeStep step;
    const auto it = j.find("stages");
    if (it == j.end()) {
      for (const instruments::StageConfig& s : bench_.stages) step.stages.push_back(s.name);
      return step;
    }
    if (!it->is_array() || !clean(p + "/stages")) return step;
    for (std::size_t i = 0; i < it->size(); ++i) {
      const std::string q = p + "/stages/" + std::to_string(i);
      const std::string name = (*it)[i].get<std::string>();
      if (std::find(step.stages.begin(), step.stages.end(), name) != step.stages.end()) {
        fail(q, "\"" + name + "\" is listed twice");
        continue;
      }
      if (stage((*it)[i], q)) step.stages.push_back(name);
    }
    return step;
  }

  MoveStep decode_move(const json& j, const std::string& p) {
    MoveStep step;
    const instruments::StageConfig* s = nullptr;
    if (j.contains("stage")) s = stage(j.at("stage"), p + "/stage");
    if (s) step.stage = s->name;
    if (const json* v = number_at(j, p + "/position_deg")) {
      step.position_deg = v->get<double>();
      if (s) check_position(*s, step.position_deg, p + "/position_deg");
    }
    return step;
  }

  SweepStep decode_sweep(const json& j, const std::string& p) {
    SweepStep step;
    const instruments::StageConfig* s = nullptr;
    if (j.contains("stage")) s = stage(j.at("stage"), p + "/stage");
    if (s && s != &bench_.sweep_stage()) {
      fail(p + "/stage", "\"" + s->name + "\" is not the sweep stage of " + bench_label() + " (\"" +
                             bench_.sweep_stage().name +
                             "\", the one that tilts the sensor through gravity)");
      s = nullptr;
    }
    if (s) step.stage = s->name;
    if (const json* v = string_at(j, p + "/axis"))
      step.axis = calibration::axis_from_name(v->get<std::string>()).value_or(calibration::Axis::x);
    if (const json* v = number_at(j, p + "/start_deg")) step.start_deg = v->get<double>();
    bool step_ok = false;
    if (const json* v = number_at(j, p + "/step_deg")) {
      step.step_deg = v->get<double>();
      step_ok = step.step_deg != 0;
      if (!step_ok) fail(p + "/step_deg", "must not be 0");
    }
    bool count_ok = false;
    if (const json* v = number_at(j, p + "/count"); v && v->is_number_integer()) {
      const long long n = v->get<long long>();
      count_ok = n >= 1 && n <= max_positions;
      if (n < 1) fail(p + "/count", "must be >= 1");
      if (n > max_positions) fail(p + "/count", "must be <= " + std::to_string(max_positions));
      if (count_ok) step.count = static_cast<int>(n);
    }
    if (const json* v = string_at(j, p + "/direction"))
      step.direction = v->get<std::string>() == "negative" ? -1 : +1;
    // Wherever the engine puts the sweep's first position, a sweep wider than the soft limits
    // cannot fit: say so now rather than at the position that hits the limit.
    if (s && step_ok && count_ok) {
      const double span_deg = std::abs(step.step_deg) * (step.count - 1);
      const double room_deg = s->soft_limits_deg[1] - s->soft_limits_deg[0];
      if (span_deg > room_deg)
        fail(p + "/count", "the sweep spans " + format_number(span_deg) + " deg, more than the " +
                               format_number(room_deg) +
                               " deg between the soft limits of stage \"" + s->name + "\"");
    }
    step.channels = channels(j, p);
    // The calibration of a sweep needs the output of its axis under test.
    const std::string output =
        std::string("u_") + static_cast<char>(std::tolower(calibration::name_of(step.axis)));
    if (clean(p + "/axis") && j.contains("axis") && !bench_.meter_for(step.axis))
      fail(p + "/axis", "no meter reads " + output + ", the output of the axis under test " +
                            calibration::name_of(step.axis) + ", on " + bench_label());
    else if (clean(p + "/channels") && clean(p + "/axis") && j.contains("axis") &&
             j.contains("channels") &&
             std::find(step.channels.begin(), step.channels.end(), step.axis) ==
                 step.channels.end())
      fail(p + "/channels", "must include " + output + ", the output of the axis under test " +
                                calibration::name_of(step.axis));
    return step;
  }

  DwellStep decode_dwell(const json& j, const std::string& p) {
    DwellStep step;
    if (const auto n = count_in(j, p + "/readings", 1, max_readings,
                                " (the 34401A's reading memory holds 512)"))
      step.readings = *n;
    step.channels = channels(j, p);
    if (const json* v = string_at(j, p + "/label")) step.label = v->get<std::string>();
    return step;
  }

  ParkStep decode_park(const json& j, const std::string& p) {
    ParkStep step;
    const auto it = j.find("positions_deg");
    if (it == j.end()) {
      for (const instruments::StageConfig& s : bench_.stages)
        step.positions_deg.emplace_back(s.name, 0.0);
      return step;
    }
    if (!it->is_object() || !clean_container(p + "/positions_deg")) return step;
    for (const auto& [name, value] : it->items()) {
      const std::string q = p + "/positions_deg/" + pointer_of({name}).substr(1);
      if (!value.is_number() || !clean(q)) continue;
      const instruments::StageConfig* s = bench_.find_stage(name);
      if (!s) {
        fail(q, "no stage \"" + name + "\" on " + bench_label() + " (it has " + stage_list() + ")");
        continue;
      }
      check_position(*s, value.get<double>(), q);
    }
    // In the bench's order, whatever the file's order.
    for (const instruments::StageConfig& s : bench_.stages)
      if (const auto v = it->find(s.name); v != it->end() && v->is_number())
        step.positions_deg.emplace_back(s.name, v->get<double>());
    return step;
  }

  // The motion values in effect for the sweep stage: the sequence's override, else the bench's.
  struct Motion {
    double speed_deg_per_s, acceleration_deg_per_s2, settle_s, tolerance_deg;
  };
  Motion sweep_motion(const Sequence& seq) const {
    const instruments::StageConfig& s = bench_.sweep_stage();
    return {seq.motion.speed_deg_per_s.value_or(s.speed_deg_per_s),
            seq.motion.acceleration_deg_per_s2.value_or(s.acceleration_deg_per_s2),
            seq.motion.settle_s.value_or(s.settle_s),
            seq.motion.tolerance_deg.value_or(s.tolerance_deg)};
  }

  // What the schema cannot know: the overrides must fit every stage's registers (the drive
  // takes counts/s as a u16 or i32; a speed that rounds to 0 counts/s never arrives), and the
  // in-position tolerance must be well below the step, or the engine takes a position it has not
  // left for the next one.
  void check_motion(const Sequence& seq) {
    const auto fits = [&](const char* key, std::optional<double> value,
                          instruments::StageField field, const char* unit) {
      const std::string p = std::string("/motion/") + key;
      if (!value || !clean(p)) return;
      for (const instruments::StageConfig& s : bench_.stages) {
        if (!s.profile.has(field)) continue;
        const double counts = *value * s.counts_per_deg;
        const double max_counts =
            s.profile.at(field).type == instruments::RegisterType::u16 ? 65535.0 : 2147483647.0;
        if (std::round(counts) < 1 || std::round(counts) > max_counts) {
          fail(p, format_number(*value) + " " + unit + " is " + count_text(std::round(counts)) +
                      " counts for stage \"" + s.name + "\" (" + format_number(s.counts_per_deg) +
                      " counts/deg); its " + std::string(instruments::name_of(field)) +
                      " register holds 1.." + count_text(max_counts));
          return;
        }
      }
    };
    fits("speed_deg_per_s", seq.motion.speed_deg_per_s, instruments::StageField::speed, "deg/s");
    fits("acceleration_deg_per_s2", seq.motion.acceleration_deg_per_s2,
         instruments::StageField::acceleration, "deg/s^2");

    const double tolerance = sweep_motion(seq).tolerance_deg;
    const bool overridden = seq.motion.tolerance_deg.has_value();
    if (overridden && !clean("/motion/tolerance_deg")) return;
    for (std::size_t i = 0; i < seq.steps.size(); ++i) {
      const auto* sweep = std::get_if<SweepStep>(&seq.steps[i]);
      if (!sweep || sweep->count < 2 || sweep->step_deg == 0) continue;
      const double half_step = std::abs(sweep->step_deg) / 2;
      if (tolerance < half_step) continue;
      if (overridden)
        fail("/motion/tolerance_deg",
             format_number(tolerance) + " deg is not below half the step of " + step_pointers_[i] +
                 " (" + format_number(std::abs(sweep->step_deg)) +
                 " deg): the stage would be taken to be at a position it has not reached");
      else
        fail(step_pointers_[i] + "/step_deg", format_number(std::abs(sweep->step_deg)) +
                                                  " deg is not more than twice the "
                                                  "in-position tolerance of stage \"" +
                                                  bench_.sweep_stage().name + "\" (" +
                                                  format_number(tolerance) + " deg)");
      return;  // one error says it; the others would repeat it
    }
  }

  // The plan is made (and held in memory) before the campaign starts: cap its size and length.
  void check_plan(const Sequence& seq) {
    long long positions = 0, readings = 0;
    double seconds = 0;
    const Motion m = sweep_motion(seq);
    const double scale = bench_.time_scale.value_or(1.0);
    const double integration_s =
        seq.meter.nplc / bench_.mains_frequency_hz * (seq.meter.autozero == Autozero::on ? 2 : 1) +
        seq.meter.trigger_delay_s.value_or(0);
    for (const Step& step : seq.steps) {
      if (const auto* sweep = std::get_if<SweepStep>(&step)) {
        positions += sweep->count;
        readings += static_cast<long long>(sweep->count) * seq.meter.samples_per_position;
        // A lower bound: each step's move (trapezoid profile), the settle and the samples.
        const double d = std::abs(sweep->step_deg), v = m.speed_deg_per_s,
                     a = m.acceleration_deg_per_s2;
        const double move_s = d >= v * v / a ? d / v + v / a : 2 * std::sqrt(d / a);
        seconds += sweep->count *
                   ((move_s + m.settle_s) * scale + seq.meter.samples_per_position * integration_s);
      } else if (const auto* dwell = std::get_if<DwellStep>(&step)) {
        positions += 1;
        readings += dwell->readings;
        seconds += dwell->readings * integration_s;
      }
    }
    if (positions > max_positions)
      fail("/steps", "the sequence measures " + std::to_string(positions) +
                         " positions, more than " + std::to_string(max_positions));
    if (readings > max_total_readings)
      fail("/steps", "the sequence takes " + std::to_string(readings) + " readings, more than " +
                         std::to_string(max_total_readings));
    if (seconds > max_duration_s)
      fail("/steps", "the sequence would take at least " + format_number(seconds / 86400) +
                         " days, more than " + format_number(max_duration_s / 86400));
  }

  const instruments::BenchConfig& bench_;
  std::string_view source_;
  std::vector<ValidationError>& errors_;
  std::vector<std::vector<std::string>> schema_error_paths_;
  std::vector<std::string> step_pointers_;  // of each decoded step
};

}  // namespace

Sequence decode_sequence(const json& document, const instruments::BenchConfig& bench,
                         std::string_view source, std::vector<ValidationError>& errors) {
  return Decoder(bench, source, errors).decode(document);
}

}  // namespace calbench::sequences::detail
