#include "calbench/records/records.hpp"

#include <algorithm>
#include <charconv>
#include <cmath>
#include <cstdio>
#include <cstdlib>

#include "calbench/base/enum_names.hpp"
#include "calbench/jsonio/member.hpp"

namespace calbench::records {

using nlohmann::json;

RecordError::RecordError(std::string pointer, const std::string& reason)
    : std::runtime_error(pointer.empty() ? reason : pointer + ": " + reason),
      pointer_(std::move(pointer)),
      reason_(reason) {}

namespace {

// --- reading JSON with the pointer of what is wrong -------------------------------------------

std::string at(const std::string& base, std::string_view key) {
  return base + "/" + std::string(key);
}

using jsonio::member;

// The value as a T when `(v.*is)()` holds, else RecordError(pointer, expected).
template <typename T>
T as(const json& v, const std::string& pointer, bool (json::*is)() const noexcept,
     const char* expected) {
  if (!(v.*is)()) throw RecordError(pointer, expected);
  return v.get<T>();
}

std::size_t as_size(const json& v, const std::string& pointer) {
  return as<std::size_t>(v, pointer, &json::is_number_unsigned, "expected a whole number");
}

double as_double(const json& v, const std::string& pointer) {
  return as<double>(v, pointer, &json::is_number, "expected a number");
}

std::string as_string(const json& v, const std::string& pointer) {
  return as<std::string>(v, pointer, &json::is_string, "expected a string");
}

bool as_bool(const json& v, const std::string& pointer) {
  return as<bool>(v, pointer, &json::is_boolean, "expected true or false");
}

int as_int(const json& v, const std::string& pointer) {
  if (!v.is_number_integer() || v.get<long long>() < -1000000000 || v.get<long long>() > 1000000000)
    throw RecordError(pointer, "expected a whole number");
  return v.get<int>();
}

std::size_t need_size(const json& o, std::string_view key, const std::string& base) {
  const json* v = member(o, key);
  if (!v) throw RecordError(at(base, key), "missing");
  return as_size(*v, at(base, key));
}

std::optional<std::size_t> opt_size(const json& o, std::string_view key, const std::string& base) {
  const json* v = member(o, key);
  return v ? std::optional(as_size(*v, at(base, key))) : std::nullopt;
}

std::optional<double> opt_double(const json& o, std::string_view key, const std::string& base) {
  const json* v = member(o, key);
  return v ? std::optional(as_double(*v, at(base, key))) : std::nullopt;
}

std::string opt_string(const json& o, std::string_view key, const std::string& base,
                       std::string fallback = "") {
  const json* v = member(o, key);
  return v ? as_string(*v, at(base, key)) : fallback;
}

std::string need_string(const json& o, std::string_view key, const std::string& base) {
  const json* v = member(o, key);
  if (!v) throw RecordError(at(base, key), "missing");
  return as_string(*v, at(base, key));
}

json opt_json(std::optional<std::size_t> v) { return v ? json(*v) : json(nullptr); }
json opt_json(std::optional<double> v) { return v ? json(*v) : json(nullptr); }

void require_object(const json& j, const std::string& pointer) {
  if (!j.is_object()) throw RecordError(pointer, "expected an object");
}

// --- the setup -------------------------------------------------------------------------------

std::string autozero_checked(const std::string& s, const std::string& pointer) {
  if (s != "on" && s != "off" && s != "once")
    throw RecordError(pointer, "expected on, off or once");
  return s;
}

calibration::Axis channel_of(const std::string& key, const std::string& pointer) {
  for (calibration::Axis c : calibration::all_axes)
    if (channel_key(c) == key) return c;
  throw RecordError(pointer, "expected u_x, u_y or u_z");
}

calibration::Axis reference_channel_of(const std::string& key, const std::string& pointer) {
  for (calibration::Axis c : calibration::all_axes)
    if (reference_key(c) == key) return c;
  throw RecordError(pointer, "expected ref_x, ref_y or ref_z");
}

// A stage's numbers, written always and read as 0 when absent.
struct StageNumber {
  std::string_view key;
  double StageSetup::*member;
};
constexpr StageNumber stage_numbers[] = {
    {"counts_per_deg", &StageSetup::counts_per_deg},
    {"speed_deg_per_s", &StageSetup::speed_deg_per_s},
    {"acceleration_deg_per_s2", &StageSetup::acceleration_deg_per_s2},
    {"tolerance_deg", &StageSetup::tolerance_deg},
    {"settle_s", &StageSetup::settle_s}};

json to_json(const StageSetup& s) {
  json j = {{"name", s.name}, {"role", s.role}, {"endpoint", s.endpoint}};
  for (const StageNumber& n : stage_numbers) j[std::string(n.key)] = s.*n.member;
  return j;
}

json to_json(const MeterSetup& m) {
  return {{"name", m.name},
          {"endpoint", m.endpoint},
          {"channel", m.reference ? reference_key(m.channel) : channel_key(m.channel)},
          {"timeout_s", m.timeout_s},
          {"range_v", m.range_v ? json(*m.range_v) : json("auto")},
          {"resolution_v", opt_json(m.resolution_v)},
          {"nplc", m.nplc},
          {"integration_s", m.integration_s},
          {"samples_per_position", m.samples_per_position},
          {"autozero", m.autozero},
          {"trigger_delay_s", m.trigger_delay_s ? json(*m.trigger_delay_s) : json("auto")}};
}

StageSetup stage_setup_from_json(const json& j, const std::string& p) {
  require_object(j, p);
  StageSetup s;
  s.name = need_string(j, "name", p);
  s.role = opt_string(j, "role", p);
  s.endpoint = opt_string(j, "endpoint", p);
  for (const StageNumber& n : stage_numbers) s.*n.member = opt_double(j, n.key, p).value_or(0);
  return s;
}

// "auto" (or absent) for a setting the meter chooses itself.
std::optional<double> number_or_auto(const json& o, std::string_view key, const std::string& p) {
  const json* v = member(o, key);
  if (!v || (v->is_string() && v->get<std::string>() == "auto")) return std::nullopt;
  return as_double(*v, at(p, key));
}

MeterSetup meter_setup_from_json(const json& j, const std::string& p) {
  require_object(j, p);
  MeterSetup m;
  m.name = need_string(j, "name", p);
  m.endpoint = opt_string(j, "endpoint", p);
  const std::string channel = need_string(j, "channel", p);
  m.reference = channel.rfind("ref_", 0) == 0;
  m.channel = m.reference ? reference_channel_of(channel, at(p, "channel"))
                          : channel_of(channel, at(p, "channel"));
  m.timeout_s = opt_double(j, "timeout_s", p).value_or(0);
  m.range_v = number_or_auto(j, "range_v", p);
  m.resolution_v = opt_double(j, "resolution_v", p);
  m.nplc = opt_double(j, "nplc", p).value_or(10);
  m.integration_s = opt_double(j, "integration_s", p).value_or(0);
  if (const json* v = member(j, "samples_per_position"))
    m.samples_per_position = as_int(*v, at(p, "samples_per_position"));
  m.autozero = autozero_checked(opt_string(j, "autozero", p, "on"), at(p, "autozero"));
  m.trigger_delay_s = number_or_auto(j, "trigger_delay_s", p);
  return m;
}

// --- the records -----------------------------------------------------------------------------

// The journal's "type" of each record, in Body's order; an Unknown keeps its own.
constexpr std::string_view record_types[] = {"start",   "reading",     "fault",    "stage_fault",
                                             "rehome",  "alarm_reset", "overload", "pause",
                                             "resume",  "prompt",      "ack",      "sweep_complete",
                                             "resumed", "shutdown",    "end",      "conditions"};
static_assert(std::size(record_types) + 1 == std::variant_size_v<Body>);

template <class T>
constexpr std::string_view type_of = record_types[base::index_in_variant<Body, T>()];

json stage_angles_json(const StageAngles& a) {
  return {{"sweep", a.sweep_deg}, {"index", a.index_deg}};
}

StageAngles stage_angles_from_json(const json& j, const std::string& p) {
  require_object(j, p);
  StageAngles a;
  const json* sweep = member(j, "sweep");
  if (!sweep) throw RecordError(at(p, "sweep"), "missing");
  a.sweep_deg = as_double(*sweep, at(p, "sweep"));
  a.index_deg = opt_double(j, "index", p).value_or(0);
  return a;
}

// A shutdown or an end: its type, its state, and its error when there is one.
json run_stop_json(std::string_view type, const RunStop& s) {
  json j{{"type", type}, {"state", s.state}};
  if (!s.error.empty()) j["error"] = s.error;
  return j;
}

void fault_fields(json& j, const InstrumentFault& f) {
  if (f.step) j["step"] = *f.step;
  if (f.position) j["position"] = *f.position;
  j["phase"] = f.phase;
  j["instrument"] = f.instrument;
  j["command"] = f.command;
  j["error"] = f.error;
  j["attempt"] = f.attempt;
  j["retryable"] = f.retryable;
  j["retry_in_s"] = f.retry_in_s;
}

InstrumentFault fault_from_json(const json& j) {
  InstrumentFault f;
  f.step = opt_size(j, "step", "");
  f.position = opt_size(j, "position", "");
  f.phase = opt_string(j, "phase", "");
  f.instrument = need_string(j, "instrument", "");
  f.command = opt_string(j, "command", "");
  f.error = opt_string(j, "error", "", "fault");
  if (const json* v = member(j, "attempt")) f.attempt = as_int(*v, "/attempt");
  if (const json* v = member(j, "retryable")) f.retryable = as_bool(*v, "/retryable");
  f.retry_in_s = opt_double(j, "retry_in_s", "").value_or(0);
  return f;
}

json body_json(const Body& body) {
  struct Visitor {
    json operator()(const Start& s) const {
      json j{{"type", type_of<Start>},
             {"run", s.run},
             {"time_unix_s", s.time_unix_s},
             {"total_positions", s.total_positions}};
      if (!s.software_version.empty()) j["software_version"] = s.software_version;
      if (s.bench) j["bench"] = to_json(*s.bench);
      return j;
    }
    json operator()(const Reading& r) const {
      json channels = json::object();
      for (calibration::Axis c : calibration::all_axes) {
        const auto k = std::size_t(calibration::index_of(c));
        if (const auto& ch = r.channels[k])
          channels[channel_key(c)] = {
              {"meter", ch->meter}, {"samples_v", ch->samples_v}, {"overloads", ch->overloads}};
        if (const auto& ch = r.reference_channels[k])
          channels[reference_key(c)] = {
              {"meter", ch->meter}, {"samples_v", ch->samples_v}, {"overloads", ch->overloads}};
      }
      json j{{"type", type_of<Reading>},
             {"step", r.step},
             {"position", r.position},
             {"axis", r.axis ? json(std::string(1, calibration::name_of(*r.axis))) : json(nullptr)},
             {"angle_deg", opt_json(r.angle_deg)},
             {"dwell", r.dwell},
             {"commanded_deg", stage_angles_json(r.commanded_deg)},
             {"measured_deg", stage_angles_json(r.measured_deg)},
             {"channels", std::move(channels)},
             {"time_s", r.time_s}};
      if (r.tolerance_deg) j["tolerance_deg"] = *r.tolerance_deg;
      if (r.f_g) j["f_g"] = {(*r.f_g)[0], (*r.f_g)[1], (*r.f_g)[2]};
      return j;
    }
    json operator()(const Fault& f) const {
      json j{{"type", type_of<Fault>}};
      fault_fields(j, f);
      return j;
    }
    json operator()(const StageFault& f) const {
      json j{{"type", type_of<StageFault>}};
      fault_fields(j, f);
      return j;
    }
    json operator()(const Rehome& r) const {
      return {{"type", type_of<Rehome>},
              {"stage", r.stage},
              {"step", opt_json(r.step)},
              {"position", opt_json(r.position)},
              {"reason", r.reason}};
    }
    json operator()(const AlarmReset& a) const {
      return {{"type", type_of<AlarmReset>}, {"stage", a.stage}, {"alarm", a.alarm}};
    }
    json operator()(const Overload& o) const {
      return {{"type", type_of<Overload>},  {"step", o.step},         {"position", o.position},
              {"instrument", o.instrument}, {"readings", o.readings}, {"error", o.error}};
    }
    json operator()(const Pause&) const { return {{"type", type_of<Pause>}}; }
    json operator()(const Resume&) const { return {{"type", type_of<Resume>}}; }
    json operator()(const Prompt& p) const {
      return {{"type", type_of<Prompt>}, {"step", p.step}, {"message", p.message}};
    }
    json operator()(const Ack& a) const { return {{"type", type_of<Ack>}, {"step", a.step}}; }
    json operator()(const SweepComplete& s) const {
      return {{"type", type_of<SweepComplete>},
              {"step", s.step},
              {"first_position", s.first_position},
              {"last_position", s.last_position},
              {"calibration", s.calibration},
              {"not_computed", s.not_computed ? json(*s.not_computed) : json(nullptr)}};
    }
    json operator()(const Resumed& r) const {
      json j{{"type", type_of<Resumed>}, {"done", r.done}, {"total", r.total}};
      if (r.bench) j["bench"] = to_json(*r.bench);
      return j;
    }
    json operator()(const Shutdown& s) const { return run_stop_json(type_of<Shutdown>, s); }
    json operator()(const End& e) const { return run_stop_json(type_of<End>, e); }
    json operator()(const Conditions& c) const {
      return {{"type", type_of<Conditions>},
              {"instrument", c.instrument},
              {"temperature_degc", c.temperature_degc},
              {"relative_humidity_pct", opt_json(c.relative_humidity_pct)},
              {"when", c.when},
              {"step", opt_json(c.step)},
              {"position", opt_json(c.position)},
              {"time_s", c.time_s}};
    }
    json operator()(const Unknown& u) const { return u.json; }
  };
  return std::visit(Visitor{}, body);
}

Reading reading_from_json(const json& j) {
  Reading r;
  r.step = need_size(j, "step", "");
  r.position = need_size(j, "position", "");
  if (const json* a = member(j, "axis")) {
    const auto axis = calibration::axis_from_name(as_string(*a, "/axis"));
    if (!axis) throw RecordError("/axis", "expected X, Y or Z");
    r.axis = axis;
  }
  r.angle_deg = opt_double(j, "angle_deg", "");
  if (const json* d = member(j, "dwell")) r.dwell = as_bool(*d, "/dwell");
  // Journals of older versions hold the commanded angles in `sweep_deg` and `index_deg` (their
  // `commanded_deg` is keyed by stage name and not read); `commanded_deg` is keyed by role, as
  // `measured_deg` is.
  if (const json* sweep = member(j, "sweep_deg")) {
    r.commanded_deg.sweep_deg = as_double(*sweep, "/sweep_deg");
    r.commanded_deg.index_deg = opt_double(j, "index_deg", "").value_or(0);
  } else if (const json* c = member(j, "commanded_deg")) {
    r.commanded_deg = stage_angles_from_json(*c, "/commanded_deg");
  } else {
    throw RecordError("/commanded_deg", "missing (and no sweep_deg either)");
  }
  if (const json* m = member(j, "measured_deg"))
    r.measured_deg = stage_angles_from_json(*m, "/measured_deg");
  else
    r.measured_deg = r.commanded_deg;  // hand-written replay journals
  r.tolerance_deg = opt_double(j, "tolerance_deg", "");
  if (const json* f = member(j, "f_g")) {
    if (!f->is_array() || f->size() != 3) throw RecordError("/f_g", "expected 3 numbers");
    calibration::Vector3 v{};
    for (std::size_t k = 0; k < 3; ++k) v[k] = as_double((*f)[k], "/f_g/" + std::to_string(k));
    r.f_g = v;
  }
  const json* channels = member(j, "channels");
  if (!channels) throw RecordError("/channels", "missing");
  require_object(*channels, "/channels");
  for (const auto& [key, c] : channels->items()) {
    const std::string p = "/channels/" + key;
    const bool reference = key.rfind("ref_", 0) == 0;
    const calibration::Axis axis = reference ? reference_channel_of(key, p) : channel_of(key, p);
    require_object(c, p);
    ChannelSamples s;
    s.meter = need_string(c, "meter", p);
    const json* samples = member(c, "samples_v");
    if (!samples || !samples->is_array())
      throw RecordError(at(p, "samples_v"), "expected an array");
    s.samples_v.reserve(samples->size());
    for (std::size_t k = 0; k < samples->size(); ++k)
      s.samples_v.push_back(as_double((*samples)[k], at(p, "samples_v") + "/" + std::to_string(k)));
    s.overloads = opt_size(c, "overloads", p).value_or(0);
    (reference ? r.reference_channels : r.channels)[std::size_t(calibration::index_of(axis))] =
        std::move(s);
  }
  r.time_s = opt_double(j, "time_s", "").value_or(0);
  return r;
}

Body body_from_json(const json& j, const std::string& type) {
  if (type == type_of<Start>) {
    Start s;
    s.run = opt_string(j, "run", "");
    s.time_unix_s = opt_double(j, "time_unix_s", "").value_or(0);
    s.total_positions = opt_size(j, "total_positions", "").value_or(0);
    s.software_version = opt_string(j, "software_version", "");
    if (const json* b = member(j, "bench")) s.bench = bench_setup_from_json(*b, "/bench");
    return s;
  }
  if (type == type_of<Reading>) return reading_from_json(j);
  if (type == type_of<Fault>) return Fault{fault_from_json(j)};
  if (type == type_of<StageFault>) return StageFault{fault_from_json(j)};
  if (type == type_of<Rehome>)
    return Rehome{opt_string(j, "stage", ""), opt_size(j, "step", ""), opt_size(j, "position", ""),
                  opt_string(j, "reason", "")};
  if (type == type_of<AlarmReset>)
    return AlarmReset{opt_string(j, "stage", ""), opt_string(j, "alarm", "")};
  if (type == type_of<Overload>)
    return Overload{need_size(j, "step", ""), need_size(j, "position", ""),
                    opt_string(j, "instrument", ""), opt_size(j, "readings", "").value_or(0),
                    opt_string(j, "error", "")};
  if (type == type_of<Pause>) return Pause{};
  if (type == type_of<Resume>) return Resume{};
  if (type == type_of<Prompt>)
    return Prompt{need_size(j, "step", ""), opt_string(j, "message", "")};
  if (type == type_of<Ack>) return Ack{need_size(j, "step", "")};
  if (type == type_of<SweepComplete>) {
    SweepComplete s;
    s.step = need_size(j, "step", "");
    s.first_position = opt_size(j, "first_position", "").value_or(0);
    s.last_position = opt_size(j, "last_position", "").value_or(0);
    const auto it = j.find("calibration");
    s.calibration = it == j.end() ? json(nullptr) : *it;
    if (!s.calibration.is_null() && !s.calibration.is_object())
      throw RecordError("/calibration", "expected an object or null");
    if (const json* n = member(j, "not_computed")) s.not_computed = as_string(*n, "/not_computed");
    return s;
  }
  if (type == type_of<Resumed>) {
    Resumed r;
    r.done = opt_size(j, "done", "").value_or(0);
    r.total = opt_size(j, "total", "").value_or(0);
    if (const json* b = member(j, "bench")) r.bench = bench_setup_from_json(*b, "/bench");
    return r;
  }
  if (type == type_of<Shutdown>)
    return Shutdown{opt_string(j, "state", "", "interrupted"), opt_string(j, "error", "")};
  if (type == type_of<End>) return End{need_string(j, "state", ""), opt_string(j, "error", "")};
  if (type == type_of<Conditions>) {
    Conditions c;
    c.instrument = need_string(j, "instrument", "");
    const json* t = member(j, "temperature_degc");
    if (!t) throw RecordError("/temperature_degc", "missing");
    c.temperature_degc = as_double(*t, "/temperature_degc");
    if (const json* h = member(j, "relative_humidity_pct"); h && !h->is_null())
      c.relative_humidity_pct = as_double(*h, "/relative_humidity_pct");
    c.when = opt_string(j, "when", "");
    c.step = opt_size(j, "step", "");
    c.position = opt_size(j, "position", "");
    c.time_s = opt_double(j, "time_s", "").value_or(0);
    return c;
  }
  return Unknown{type, j};
}

std::string number(double v) {
  char buffer[40];
  std::snprintf(buffer, sizeof buffer, "%.12g", v);
  return buffer;
}

// The value readings.csv holds: printed with 12 significant digits and read back.
double as_written(double v) {
  const std::string text = number(v);
  return std::strtod(text.c_str(), nullptr);
}

}  // namespace

std::string channel_key(calibration::Axis channel) {
  return std::string("u_") + char('x' + calibration::index_of(channel));
}

std::string reference_key(calibration::Axis channel) {
  return std::string("ref_") + char('x' + calibration::index_of(channel));
}

std::string_view name_of(const Body& body) {
  if (const auto* unknown = std::get_if<Unknown>(&body)) return unknown->type;
  return record_types[body.index()];
}

json to_json(const BenchSetup& b) {
  json stages = json::array(), meters = json::array();
  for (const StageSetup& s : b.stages) stages.push_back(to_json(s));
  for (const MeterSetup& m : b.meters) meters.push_back(to_json(m));
  return {{"name", b.name},
          {"mains_frequency_hz", b.mains_frequency_hz},
          {"time_scale", opt_json(b.time_scale)},
          {"stages", std::move(stages)},
          {"meters", std::move(meters)}};
}

BenchSetup bench_setup_from_json(const json& j, const std::string& p) {
  require_object(j, p);
  BenchSetup b;
  b.name = opt_string(j, "name", p);
  b.mains_frequency_hz = opt_double(j, "mains_frequency_hz", p).value_or(50);
  b.time_scale = opt_double(j, "time_scale", p);
  for (const char* key : {"stages", "meters"}) {
    const json* list = member(j, key);
    if (!list) continue;
    if (!list->is_array()) throw RecordError(at(p, key), "expected an array");
    for (std::size_t k = 0; k < list->size(); ++k) {
      const std::string q = at(p, key) + "/" + std::to_string(k);
      if (key[0] == 's')
        b.stages.push_back(stage_setup_from_json((*list)[k], q));
      else
        b.meters.push_back(meter_setup_from_json((*list)[k], q));
    }
  }
  return b;
}

json to_json(const Record& record) {
  json j = body_json(record.body);
  if (!record.time.empty()) j["time"] = record.time;
  return j;
}

Record record_from_json(const json& j) {
  if (!j.is_object()) throw RecordError("", "not an object with a \"type\"");
  const auto type = j.find("type");
  if (type == j.end() || !type->is_string())
    throw RecordError("/type", "not an object with a \"type\"");
  Record r{body_from_json(j, type->get<std::string>()), ""};
  if (const json* t = member(j, "time")) r.time = as_string(*t, "/time");
  if (auto* unknown = std::get_if<Unknown>(&r.body)) unknown->json.erase("time");  // in r.time
  return r;
}

std::string to_line(const Record& record) {
  const auto dump = [](const json& j) {
    return j.dump(-1, ' ', false, json::error_handler_t::replace);
  };
  // A sweep's calibration grows with the run: dumped where it is rather than copied into the
  // record's JSON first. "calibration" is the line's first key (keys are sorted), so the line
  // is the rest of the record's with the calibration in place of its null.
  if (const auto* s = record.get<SweepComplete>(); s && !s->calibration.is_null()) {
    const std::string rest = dump(to_json(Record{
        SweepComplete{s->step, s->first_position, s->last_position, nullptr, s->not_computed},
        record.time}));
    constexpr std::string_view head = "{\"calibration\":null";
    if (rest.compare(0, head.size(), head) == 0)
      return "{\"calibration\":" + dump(s->calibration) + rest.substr(head.size());
  }
  return dump(to_json(record));
}

std::string_view readings_csv_header() {
  return "step,position,axis,angle_deg,sweep_deg,index_deg,u_x,u_y,u_z,u_x_sd_v,u_y_sd_v,u_z_sd_v,"
         "samples,f_x_g,f_y_g,f_z_g,time_s\n";
}

std::string readings_csv_row(const Reading& r) {
  std::string out = std::to_string(r.step) + "," + std::to_string(r.position) + ",";
  if (r.axis) out += calibration::name_of(*r.axis);
  out += ",";
  if (r.angle_deg) out += number(*r.angle_deg);
  // readings.csv has always held the measured angles under these names.
  out += "," + number(r.measured_deg.sweep_deg) + "," + number(r.measured_deg.index_deg) + ",";
  std::string means, sds;
  std::size_t samples = 0;
  for (const auto& ch : r.channels) {
    if (ch && !ch->samples_v.empty()) {
      means += number(mean_of(ch->samples_v));
      if (ch->samples_v.size() > 1) sds += number(sample_std_dev_of(ch->samples_v));
      samples = std::max(samples, ch->samples_v.size());
    }
    means += ",";
    sds += ",";
  }
  // None only when every channel read overloads alone (the engine journals no such reading).
  out += means + sds + (samples ? std::to_string(samples) : std::string()) + ",";
  if (r.f_g)
    out += number((*r.f_g)[0]) + "," + number((*r.f_g)[1]) + "," + number((*r.f_g)[2]);
  else
    out += ",,";
  out += "," + number(r.time_s) + "\n";
  return out;
}

calibration::Reading calibration_row(const Reading& r, std::size_t line) {
  calibration::Reading c;
  c.axis_under_test = r.axis;
  if (r.angle_deg) c.angle_deg = as_written(*r.angle_deg);
  // As calibrate reads the row back: its one samples column (the most of any channel) counts
  // for every channel with an output, with the channel's standard deviation where it has one.
  std::size_t samples = 0;
  for (const auto& ch : r.channels)
    if (ch) samples = std::max(samples, ch->samples_v.size());
  for (std::size_t k = 0; k < 3; ++k)
    if (r.channels[k] && !r.channels[k]->samples_v.empty()) {
      const std::vector<double>& v = r.channels[k]->samples_v;
      c.output[k] = as_written(mean_of(v));
      c.samples[k] = samples;
      if (v.size() > 1) c.output_sd_v[k] = as_written(sample_std_dev_of(v));
    }
  if (r.f_g)
    c.specific_force_g = calibration::Vector3{as_written((*r.f_g)[0]), as_written((*r.f_g)[1]),
                                              as_written((*r.f_g)[2])};
  c.source_line = line;
  return c;
}

void JournalSummary::add(const Record& record) {
  ++records;
  std::visit(
      [&](const auto& b) {
        using T = std::decay_t<decltype(b)>;
        if constexpr (std::is_same_v<T, Start>) {
          start = b;
          if (b.bench) bench = b.bench;
        } else if constexpr (std::is_same_v<T, Reading>) {
          if (b.position >= measured.size()) measured.resize(b.position + 1, false);
          if (!measured[b.position]) ++measured_count;
          measured[b.position] = true;
        } else if constexpr (std::is_same_v<T, Ack>) {
          if (!is_acknowledged(b.step)) acknowledged_steps.push_back(b.step);
        } else if constexpr (std::is_same_v<T, SweepComplete>) {
          calibration = b.calibration;
        } else if constexpr (std::is_same_v<T, Fault> || std::is_same_v<T, StageFault>) {
          last_error = b.error;
        } else if constexpr (std::is_same_v<T, Resumed>) {
          end_state.reset();  // what ended before it is history
          if (b.bench) bench = b.bench;
        } else if constexpr (std::is_same_v<T, Conditions>) {
          if (!conditions) conditions.emplace();
          conditions->add(b);
        } else if constexpr (std::is_same_v<T, End>) {
          if (!b.error.empty()) last_error = b.error;
          if (b.state == "completed" || b.state == "aborted" || b.state == "failed")
            end_state = b.state;
        }
      },
      record.body);
}

bool JournalSummary::is_acknowledged(std::size_t step) const {
  return std::find(acknowledged_steps.begin(), acknowledged_steps.end(), step) !=
         acknowledged_steps.end();
}

}  // namespace calbench::records
