#include "calbench/instruments/bench_config.hpp"

#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "calbench/instruments/uri.hpp"

namespace calbench::instruments {

BenchConfigError::BenchConfigError(std::string source, std::string json_pointer,
                                   const std::string& reason)
    : std::runtime_error(source + ": " + (json_pointer.empty() ? "/" : json_pointer) + ": " +
                         reason),
      source_(std::move(source)),
      pointer_(std::move(json_pointer)) {}

const SimStageOptions& SimulationConfig::stage_options(std::string_view stage_name) const {
  static const SimStageOptions defaults;
  for (const auto& [name, options] : stages)
    if (name == stage_name) return options;
  return defaults;
}

const StageConfig* BenchConfig::find_stage(std::string_view stage_name) const {
  for (const StageConfig& s : stages)
    if (s.name == stage_name) return &s;
  return nullptr;
}

const MeterConfig* BenchConfig::find_meter(std::string_view meter_name) const {
  for (const MeterConfig& m : meters)
    if (m.name == meter_name) return &m;
  return nullptr;
}

const MeterConfig* BenchConfig::meter_for(calibration::Axis channel) const {
  for (const MeterConfig& m : meters)
    if (m.channel == channel) return &m;
  return nullptr;
}

calibration::BenchKinematics BenchConfig::kinematics() const {
  calibration::BenchKinematics k;
  k.sweep_axis = sweep_stage().axis;
  if (const StageConfig* index = index_stage()) k.index_axis = index->axis;
  k.sensor_mount = sensor_mount;
  return k;
}

calibration::Vector3 BenchConfig::specific_force_g(double sweep_deg, double index_deg) const {
  return calibration::specific_force_g(kinematics(), sweep_deg, index_stage() ? index_deg : 0.0);
}

namespace {

using nlohmann::json;

// Walks the document keeping the JSON pointer of the value at hand, so that every error says
// where it is.
class Reader {
 public:
  explicit Reader(std::string source) : source_(std::move(source)) {}

  [[noreturn]] void fail(const std::string& pointer, const std::string& reason) const {
    throw BenchConfigError(source_, pointer, reason);
  }

  const json& require(const json& object, const std::string& pointer, const char* key) const {
    const auto it = object.find(key);
    if (it == object.end()) fail(pointer, std::string("missing required key \"") + key + "\"");
    return *it;
  }

  void require_object(const json& j, const std::string& pointer) const {
    if (!j.is_object()) fail(pointer, "must be an object");
  }

  void only_keys(const json& object, const std::string& pointer,
                 std::initializer_list<const char*> allowed) const {
    for (const auto& [key, value] : object.items()) {
      bool known = false;
      for (const char* a : allowed) known = known || key == a;
      if (!known) fail(pointer + "/" + key, "unknown key");
    }
  }

  double number(const json& j, const std::string& pointer) const {
    if (!j.is_number()) fail(pointer, "must be a number");
    const double v = j.get<double>();
    if (!std::isfinite(v)) fail(pointer, "must be finite");
    return v;
  }

  double number_or(const json& object, const std::string& pointer, const char* key,
                   double fallback) const {
    const auto it = object.find(key);
    return it == object.end() ? fallback : number(*it, pointer + "/" + key);
  }

  double positive_or(const json& object, const std::string& pointer, const char* key,
                     double fallback) const {
    const double v = number_or(object, pointer, key, fallback);
    if (!(v > 0)) fail(pointer + "/" + key, "must be > 0");
    return v;
  }

  double non_negative_or(const json& object, const std::string& pointer, const char* key,
                         double fallback) const {
    const double v = number_or(object, pointer, key, fallback);
    if (v < 0) fail(pointer + "/" + key, "must be >= 0");
    return v;
  }

  std::string string(const json& j, const std::string& pointer) const {
    if (!j.is_string()) fail(pointer, "must be a string");
    return j.get<std::string>();
  }

  std::string name(const json& j, const std::string& pointer) const {
    std::string s = string(j, pointer);
    if (s.empty()) fail(pointer, "must not be empty");
    for (char c : s)
      if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '-' || c == '_' || c == '.'))
        fail(pointer, "\"" + s + "\" may hold only letters, digits, '-', '_' and '.'");
    return s;
  }

  calibration::Vector3 vector3(const json& j, const std::string& pointer) const {
    if (!j.is_array() || j.size() != 3) fail(pointer, "must be an array of 3 numbers");
    calibration::Vector3 v{};
    for (int i = 0; i < 3; ++i) v[i] = number(j[i], pointer + "/" + std::to_string(i));
    return v;
  }

  calibration::Matrix3 matrix3(const json& j, const std::string& pointer) const {
    if (!j.is_array() || j.size() != 3) fail(pointer, "must be an array of 3 rows of 3 numbers");
    calibration::Matrix3 m{};
    for (int r = 0; r < 3; ++r) m[r] = vector3(j[r], pointer + "/" + std::to_string(r));
    return m;
  }

  const std::string& source() const { return source_; }

 private:
  std::string source_;
};

calibration::Axis parse_channel(const Reader& in, const json& j, const std::string& pointer) {
  const std::string s = in.string(j, pointer);
  if (s == "u_x") return calibration::Axis::x;
  if (s == "u_y") return calibration::Axis::y;
  if (s == "u_z") return calibration::Axis::z;
  in.fail(pointer, "\"" + s + "\" is not a channel (u_x, u_y or u_z)");
}

StageConfig parse_stage(const Reader& in, const json& j, const std::string& p) {
  in.require_object(j, p);
  in.only_keys(j, p,
               {"name", "endpoint", "profile", "counts_per_deg", "soft_limits_deg",
                "speed_deg_per_s", "acceleration_deg_per_s2", "tolerance_deg", "settle_s",
                "response_timeout_s", "kinematics", "description"});
  StageConfig s;
  s.name = in.name(in.require(j, p, "name"), p + "/name");
  s.endpoint = in.string(in.require(j, p, "endpoint"), p + "/endpoint");
  try {
    (void)parse_modbus_uri(s.endpoint);
  } catch (const UriError& e) {
    in.fail(p + "/endpoint", e.what());
  }
  const json profile = j.contains("profile") ? j.at("profile") : json("generic");
  try {
    s.profile = profile_from_json(profile);
  } catch (const std::exception& e) {
    in.fail(p + "/profile", e.what());
  }
  s.counts_per_deg = in.positive_or(j, p, "counts_per_deg", s.profile.counts_per_deg);
  s.profile.counts_per_deg = s.counts_per_deg;
  if (const auto it = j.find("soft_limits_deg"); it != j.end()) {
    const std::string q = p + "/soft_limits_deg";
    if (!it->is_array() || it->size() != 2) in.fail(q, "must be [low, high] in degrees");
    s.soft_limits_deg = {in.number((*it)[0], q + "/0"), in.number((*it)[1], q + "/1")};
    if (!(s.soft_limits_deg[0] < s.soft_limits_deg[1])) in.fail(q, "low must be below high");
  }
  s.speed_deg_per_s = in.positive_or(j, p, "speed_deg_per_s", s.speed_deg_per_s);
  s.acceleration_deg_per_s2 =
      in.positive_or(j, p, "acceleration_deg_per_s2", s.acceleration_deg_per_s2);
  s.tolerance_deg = in.positive_or(j, p, "tolerance_deg", s.tolerance_deg);
  s.settle_s = in.non_negative_or(j, p, "settle_s", s.settle_s);
  s.response_timeout_s = in.positive_or(j, p, "response_timeout_s", s.response_timeout_s);

  const std::string kp = p + "/kinematics";
  const json& k = in.require(j, p, "kinematics");
  in.require_object(k, kp);
  in.only_keys(k, kp, {"axis", "mounted_on"});
  s.axis = in.vector3(in.require(k, kp, "axis"), kp + "/axis");
  if (const auto it = k.find("mounted_on"); it != k.end() && !it->is_null())
    s.mounted_on = in.name(*it, kp + "/mounted_on");
  return s;
}

MeterConfig parse_meter(const Reader& in, const json& j, const std::string& p) {
  in.require_object(j, p);
  in.only_keys(j, p, {"name", "endpoint", "channel", "timeout_s", "description"});
  MeterConfig m;
  m.name = in.name(in.require(j, p, "name"), p + "/name");
  m.endpoint = in.string(in.require(j, p, "endpoint"), p + "/endpoint");
  try {
    (void)parse_scpi_uri(m.endpoint);
  } catch (const UriError& e) {
    in.fail(p + "/endpoint", e.what());
  }
  m.channel = parse_channel(in, in.require(j, p, "channel"), p + "/channel");
  m.timeout_s = in.positive_or(j, p, "timeout_s", m.timeout_s);
  return m;
}

calibration::Matrix3 parse_mount(const Reader& in, const json& j, const std::string& p) {
  if (j.is_null()) return calibration::identity_matrix3;
  in.require_object(j, p);
  in.only_keys(j, p, {"matrix", "rotations"});
  if (j.contains("matrix") == j.contains("rotations"))
    in.fail(p, "give exactly one of \"matrix\" and \"rotations\"");
  if (j.contains("matrix")) return in.matrix3(j.at("matrix"), p + "/matrix");
  const json& list = j.at("rotations");
  const std::string lp = p + "/rotations";
  if (!list.is_array()) in.fail(lp, "must be an array of {\"axis\": [x, y, z], \"angle_deg\": a}");
  calibration::Matrix3 m = calibration::identity_matrix3;
  for (std::size_t i = 0; i < list.size(); ++i) {
    const std::string rp = lp + "/" + std::to_string(i);
    in.require_object(list[i], rp);
    in.only_keys(list[i], rp, {"axis", "angle_deg"});
    const calibration::Vector3 axis = in.vector3(in.require(list[i], rp, "axis"), rp + "/axis");
    const double angle = in.number(in.require(list[i], rp, "angle_deg"), rp + "/angle_deg");
    try {
      // Each rotation turns the sensor about an index-table axis, after the previous ones.
      m = calibration::multiply(calibration::rotation_about(axis, angle), m);
    } catch (const std::exception& e) {
      in.fail(rp + "/axis", e.what());
    }
  }
  return m;
}

calibration::ChannelModel parse_channel_model(const Reader& in, const json& j, const std::string& p,
                                              calibration::ChannelModel m) {
  in.require_object(j, p);
  in.only_keys(j, p,
               {"offset_v", "sensitivity_v_per_g", "k2_g_per_g2", "k3_g_per_g3",
                "noise_density_g_per_sqrt_hz"});
  m.offset_v = in.number_or(j, p, "offset_v", m.offset_v);
  m.sensitivity_v_per_g = in.number_or(j, p, "sensitivity_v_per_g", m.sensitivity_v_per_g);
  if (m.sensitivity_v_per_g == 0) in.fail(p + "/sensitivity_v_per_g", "must not be 0");
  m.k2_g_per_g2 = in.number_or(j, p, "k2_g_per_g2", m.k2_g_per_g2);
  m.k3_g_per_g3 = in.number_or(j, p, "k3_g_per_g3", m.k3_g_per_g3);
  m.noise_density_g_per_sqrt_hz =
      in.non_negative_or(j, p, "noise_density_g_per_sqrt_hz", m.noise_density_g_per_sqrt_hz);
  return m;
}

SimulationConfig parse_simulation(const Reader& in, const json& j, const std::string& p,
                                  const std::vector<StageConfig>& stages) {
  in.require_object(j, p);
  in.only_keys(j, p, {"seed", "sensor", "stages", "meter", "control"});
  SimulationConfig sim;
  sim.sensor = calibration::paper_multisensor();
  if (const auto it = j.find("seed"); it != j.end()) {
    if (!it->is_number_unsigned()) in.fail(p + "/seed", "must be an unsigned integer");
    sim.seed = it->get<std::uint64_t>();
  }
  if (const auto it = j.find("sensor"); it != j.end()) {
    const std::string sp = p + "/sensor";
    in.require_object(*it, sp);
    in.only_keys(*it, sp, {"u_x", "u_y", "u_z", "axis_direction"});
    static constexpr const char* names[] = {"u_x", "u_y", "u_z"};
    for (int c = 0; c < 3; ++c)
      if (it->contains(names[c]))
        sim.sensor.channel[c] =
            parse_channel_model(in, it->at(names[c]), sp + "/" + names[c], sim.sensor.channel[c]);
    if (it->contains("axis_direction"))
      sim.sensor.axis_direction = in.matrix3(it->at("axis_direction"), sp + "/axis_direction");
  }
  if (const auto it = j.find("stages"); it != j.end()) {
    const std::string sp = p + "/stages";
    in.require_object(*it, sp);
    for (const auto& [name, o] : it->items()) {
      const std::string op = sp + "/" + name;
      bool known = false;
      for (const StageConfig& s : stages) known = known || s.name == name;
      if (!known) in.fail(op, "no stage of that name in /stages");
      in.require_object(o, op);
      in.only_keys(o, op, {"start_deg", "homed_at_start", "in_position_settle_s"});
      SimStageOptions so;
      so.start_deg = in.number_or(o, op, "start_deg", so.start_deg);
      if (const auto h = o.find("homed_at_start"); h != o.end()) {
        if (!h->is_boolean()) in.fail(op + "/homed_at_start", "must be true or false");
        so.homed_at_start = h->get<bool>();
      }
      so.in_position_settle_s =
          in.non_negative_or(o, op, "in_position_settle_s", so.in_position_settle_s);
      sim.stages.emplace_back(name, so);
    }
  }
  if (const auto it = j.find("meter"); it != j.end()) {
    const std::string mp = p + "/meter";
    in.require_object(*it, mp);
    in.only_keys(*it, mp, {"idn"});
    if (it->contains("idn")) sim.meter.idn = in.string(it->at("idn"), mp + "/idn");
  }
  if (const auto it = j.find("control"); it != j.end() && !it->is_null()) {
    sim.control = in.string(*it, p + "/control");
    try {
      const ScpiUri u = parse_scpi_uri(*sim.control);
      if (!u.is_tcp() || u.rs232_over_tcp)
        throw UriError(*sim.control, "scheme", "must be tcp://HOST:PORT");
    } catch (const UriError& e) {
      in.fail(p + "/control", e.what());
    }
  }
  return sim;
}

}  // namespace

BenchConfig parse_bench_config(std::string_view json_text, std::string_view source) {
  const Reader in{std::string(source)};
  json doc;
  try {
    doc = json::parse(json_text);
  } catch (const json::parse_error& e) {
    in.fail("", std::string("not valid JSON: ") + e.what());
  }
  in.require_object(doc, "");
  BenchConfig cfg;
  cfg.source = std::string(source);
  // Unknown top-level keys are left to their users (the daemon's own settings live here).
  cfg.schema = in.string(in.require(doc, "", "schema"), "/schema");
  if (cfg.schema != "calbench.bench/1")
    in.fail("/schema", "\"" + cfg.schema + "\" is not \"calbench.bench/1\"");
  cfg.name = doc.contains("name") ? in.string(doc.at("name"), "/name") : std::string();
  cfg.mains_frequency_hz = in.number_or(doc, "", "mains_frequency_hz", cfg.mains_frequency_hz);
  if (cfg.mains_frequency_hz != 50 && cfg.mains_frequency_hz != 60)
    in.fail("/mains_frequency_hz", "must be 50 or 60");
  if (const auto it = doc.find("time_scale"); it != doc.end() && !it->is_null()) {
    cfg.time_scale = in.number(*it, "/time_scale");
    if (*cfg.time_scale < 0) in.fail("/time_scale", "must be >= 0 (0: instant, 1: real time)");
  }

  const json& stages = in.require(doc, "", "stages");
  if (!stages.is_array() || stages.empty() || stages.size() > 2)
    in.fail("/stages", "must be an array of one or two stages (sweep, then index)");
  std::vector<StageConfig> parsed;
  std::set<std::string> names;
  for (std::size_t i = 0; i < stages.size(); ++i) {
    const std::string p = "/stages/" + std::to_string(i);
    parsed.push_back(parse_stage(in, stages[i], p));
    if (!names.insert(parsed.back().name).second)
      in.fail(p + "/name", "\"" + parsed.back().name + "\" is used twice");
  }
  // The sweep stage is mounted on the world; the index stage, if any, on the sweep stage.
  std::optional<std::size_t> sweep;
  for (std::size_t i = 0; i < parsed.size(); ++i) {
    if (parsed[i].mounted_on) continue;
    if (sweep)
      in.fail("/stages/" + std::to_string(i) + "/kinematics/mounted_on",
              "two stages are mounted on the world (mounted_on null); the index stage must be "
              "mounted on the sweep stage");
    sweep = i;
  }
  if (!sweep) in.fail("/stages", "no stage is mounted on the world (kinematics.mounted_on null)");
  cfg.stages.push_back(parsed[*sweep]);
  for (std::size_t i = 0; i < parsed.size(); ++i) {
    if (i == *sweep) continue;
    if (*parsed[i].mounted_on != parsed[*sweep].name)
      in.fail("/stages/" + std::to_string(i) + "/kinematics/mounted_on",
              "\"" + *parsed[i].mounted_on + "\" is not the sweep stage \"" + parsed[*sweep].name +
                  "\"");
    cfg.stages.push_back(parsed[i]);
  }

  const json& meters = in.require(doc, "", "meters");
  if (!meters.is_array() || meters.empty()) in.fail("/meters", "must be a non-empty array");
  for (std::size_t i = 0; i < meters.size(); ++i) {
    const std::string p = "/meters/" + std::to_string(i);
    MeterConfig m = parse_meter(in, meters[i], p);
    if (!names.insert(m.name).second)
      in.fail(p + "/name", "\"" + m.name + "\" is used twice (stage and meter names are unique)");
    if (cfg.meter_for(m.channel)) in.fail(p + "/channel", "channel read by two meters");
    cfg.meters.push_back(std::move(m));
  }

  if (const auto it = doc.find("sensor_mount"); it != doc.end())
    cfg.sensor_mount = parse_mount(in, *it, "/sensor_mount");
  if (const std::string why = calibration::check_kinematics(cfg.kinematics()); !why.empty()) {
    std::string where = "/stages/" + std::to_string(*sweep) + "/kinematics/axis";
    if (why.find("mount") != std::string::npos) where = "/sensor_mount";
    if (why.find("index") != std::string::npos)
      where = "/stages/" + std::to_string(1 - *sweep) + "/kinematics/axis";
    in.fail(where, why);
  }
  if (const auto it = doc.find("simulation"); it != doc.end() && !it->is_null())
    cfg.simulation = parse_simulation(in, *it, "/simulation", cfg.stages);
  return cfg;
}

BenchConfig load_bench_config(const std::filesystem::path& path) {
  std::ifstream file(path, std::ios::binary);
  if (!file) throw BenchConfigError(path.string(), "", "cannot open the file");
  std::ostringstream text;
  text << file.rdbuf();
  return parse_bench_config(text.str(), path.string());
}

}  // namespace calbench::instruments
