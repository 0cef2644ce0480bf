#include "calbench/instruments/bench_config.hpp"

#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <set>
#include <sstream>

#include "calbench/instruments/uri.hpp"
#include "calbench/jsonio/parse.hpp"
#include "calbench/jsonio/schema.hpp"

namespace calbench::instruments {

namespace {

std::string describe(const std::string& source, const std::vector<BenchConfigProblem>& problems) {
  std::string out;
  for (const BenchConfigProblem& p : problems) {
    if (!out.empty()) out += "\n";
    if (p.line)
      out +=
          source + ":" + std::to_string(p.line) + ":" + std::to_string(p.column) + ": " + p.reason;
    else
      out += source + ": " + (p.pointer.empty() ? "/" : p.pointer) + ": " + p.reason;
  }
  return out;
}

}  // namespace

BenchConfigError::BenchConfigError(std::string source, std::string json_pointer,
                                   const std::string& reason)
    : BenchConfigError(std::move(source), {{std::move(json_pointer), reason}}) {}

BenchConfigError::BenchConfigError(std::string source, std::vector<BenchConfigProblem> problems)
    : std::runtime_error(describe(source, problems)),
      source_(std::move(source)),
      problems_(std::move(problems)) {
  if (problems_.empty()) problems_.push_back({"", "invalid bench config"});
}

ListenAddress parse_listen_address(std::string_view text) {
  const auto colon = text.rfind(':');
  if (colon == std::string_view::npos)
    throw std::invalid_argument("\"" + std::string(text) + "\" is not HOST:PORT");
  ListenAddress a;
  std::string_view host = text.substr(0, colon);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']')
    host = host.substr(1, host.size() - 2);
  else if (host.find(':') != std::string_view::npos)
    throw std::invalid_argument("\"" + std::string(text) +
                                "\": an IPv6 address is written [ADDRESS]:PORT");
  if (host.empty()) throw std::invalid_argument("\"" + std::string(text) + "\" has no host");
  for (const char c : host)
    if (!(std::isalnum(static_cast<unsigned char>(c)) || c == '.' || c == '-' || c == ':' ||
          c == '%' || c == '_'))
      throw std::invalid_argument("\"" + std::string(host) + "\" is not a host name or address");
  const std::string_view port = text.substr(colon + 1);
  if (port.empty() || port.size() > 5 ||
      !std::all_of(port.begin(), port.end(), [](char c) { return c >= '0' && c <= '9'; }))
    throw std::invalid_argument("the port \"" + std::string(port) + "\" is not a number 0..65535");
  const unsigned long n = std::stoul(std::string(port));
  if (n > 65535)
    throw std::invalid_argument("the port " + std::to_string(n) + " is outside 0..65535");
  a.host = std::string(host);
  a.port = static_cast<std::uint16_t>(n);
  return a;
}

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
    if (m.channel == channel && !m.reference) return &m;
  return nullptr;
}

const MeterConfig* BenchConfig::reference_meter_for(calibration::Axis channel) const {
  for (const MeterConfig& m : meters)
    if (m.channel == channel && m.reference) return &m;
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

// The "endpoint" of the instrument at p, a URI that `parse` (parse_modbus_uri or parse_scpi_uri)
// accepts.
template <typename Parse>
std::string endpoint(const Reader& in, const json& j, const std::string& p, Parse&& parse) {
  std::string uri = in.string(in.require(j, p, "endpoint"), p + "/endpoint");
  try {
    (void)parse(uri);
  } catch (const UriError& e) {
    in.fail(p + "/endpoint", e.what());
  }
  return uri;
}

StageConfig parse_stage(const Reader& in, const json& j, const std::string& p) {
  in.require_object(j, p);
  in.only_keys(j, p,
               {"name", "endpoint", "profile", "counts_per_deg", "soft_limits_deg",
                "speed_deg_per_s", "acceleration_deg_per_s2", "tolerance_deg", "settle_s",
                "approach_deg", "response_timeout_s", "kinematics", "description", "asset"});
  StageConfig s;
  s.name = in.name(in.require(j, p, "name"), p + "/name");
  s.endpoint = endpoint(in, j, p, parse_modbus_uri);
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
  s.approach_deg = in.non_negative_or(j, p, "approach_deg", s.approach_deg);
  s.response_timeout_s = in.positive_or(j, p, "response_timeout_s", s.response_timeout_s);
  if (const auto it = j.find("asset"); it != j.end()) s.asset = in.string(*it, p + "/asset");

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
  in.only_keys(j, p, {"name", "endpoint", "channel", "timeout_s", "description", "asset"});
  MeterConfig m;
  m.name = in.name(in.require(j, p, "name"), p + "/name");
  m.endpoint = endpoint(in, j, p, parse_scpi_uri);
  const json& channel = in.require(j, p, "channel");
  m.reference = channel.is_string() && channel.get<std::string>().rfind("ref_", 0) == 0;
  m.channel = m.reference ? parse_channel(in, json("u_" + channel.get<std::string>().substr(4)),
                                          p + "/channel")
                          : parse_channel(in, channel, p + "/channel");
  m.timeout_s = in.positive_or(j, p, "timeout_s", m.timeout_s);
  if (const auto it = j.find("asset"); it != j.end()) m.asset = in.string(*it, p + "/asset");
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

// The multisensor's elements: ADXL335 drawn from the seed, then what the config sets for all.
calibration::Multisensor parse_multisensor(const Reader& in, const json& j, const std::string& p,
                                           std::uint64_t seed) {
  in.require_object(j, p);
  const std::size_t count = j.contains("elements") && j.at("elements").is_number_unsigned()
                                ? j.at("elements").get<std::size_t>()
                                : 9;
  calibration::Multisensor m = calibration::adxl335_multisensor(
      count, seed, in.non_negative_or(j, p, "sensitivity_spread", 0.1),
      in.non_negative_or(j, p, "offset_spread", 1.0));
  if (const auto it = j.find("noise_density_g_per_sqrt_hz"); it != j.end()) {
    const calibration::Vector3 n = in.vector3(*it, p + "/noise_density_g_per_sqrt_hz");
    for (int c = 0; c < 3; ++c)
      if (n[c] < 0)
        in.fail(p + "/noise_density_g_per_sqrt_hz/" + std::to_string(c), "must be >= 0");
    for (auto& e : m.elements)
      for (int c = 0; c < 3; ++c) e[c].noise_density_g_per_sqrt_hz = n[c];
  }
  if (const auto it = j.find("common_noise_density_g_per_sqrt_hz"); it != j.end())
    m.common_noise_density_g_per_sqrt_hz =
        in.vector3(*it, p + "/common_noise_density_g_per_sqrt_hz");
  for (int c = 0; c < 3; ++c)
    if (m.common_noise_density_g_per_sqrt_hz[c] < 0)
      in.fail(p + "/common_noise_density_g_per_sqrt_hz/" + std::to_string(c), "must be >= 0");
  if (const auto it = j.find("reference_element"); it != j.end()) {
    m.reference_element = it->get<std::size_t>();
    if (m.reference_element >= count)
      in.fail(p + "/reference_element", "must be below elements (" + std::to_string(count) + ")");
  }
  m.reference_gain = in.number_or(j, p, "reference_gain", m.reference_gain);
  if (m.reference_gain == 0) in.fail(p + "/reference_gain", "must not be 0");
  return m;
}

SimulationConfig parse_simulation(const Reader& in, const json& j, const std::string& p,
                                  const std::vector<StageConfig>& stages) {
  in.require_object(j, p);
  in.only_keys(j, p,
               {"seed", "sensor", "stages", "meter", "control", "multisensor", "environment"});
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
  if (const auto it = j.find("multisensor"); it != j.end() && !it->is_null())
    sim.sensor.multisensor = parse_multisensor(in, *it, p + "/multisensor", sim.seed);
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
  if (const auto it = j.find("environment"); it != j.end()) {
    try {
      sim.environment = parse_sim_environment(*it, p + "/environment");
    } catch (const EnvironmentConfigProblem& e) {
      in.fail(e.pointer, e.reason);
    }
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

namespace {

const jsonio::JsonSchema& bench_schema() {
  static const jsonio::JsonSchema schema(bench_schema_text());
  return schema;
}

DaemonConfig parse_daemon(const Reader& in, const json& j, const std::string& p) {
  DaemonConfig d;
  if (const auto it = j.find("listen"); it != j.end()) {
    d.listen = in.string(*it, p + "/listen");
    try {
      (void)parse_listen_address(*d.listen);
    } catch (const std::invalid_argument& e) {
      in.fail(p + "/listen", e.what());
    }
  }
  if (const auto it = j.find("token"); it != j.end()) {
    d.token = in.string(*it, p + "/token");
    if (d.token->empty()) in.fail(p + "/token", "must not be empty");
    // It travels in an HTTP header: "Authorization: Bearer TOKEN".
    for (const char c : *d.token)
      if (c <= ' ' || c > '~')
        in.fail(p + "/token", "may hold only visible ASCII characters (no spaces)");
  }
  if (const auto it = j.find("body_limit_bytes"); it != j.end()) {
    if (!it->is_number_unsigned() || it->get<std::uint64_t>() < min_daemon_body_limit_bytes ||
        it->get<std::uint64_t>() > max_daemon_body_limit_bytes)
      in.fail(p + "/body_limit_bytes", "must be an integer from " +
                                           std::to_string(min_daemon_body_limit_bytes) + " to " +
                                           std::to_string(max_daemon_body_limit_bytes));
    d.body_limit_bytes = it->get<std::uint64_t>();
  }
  return d;
}

// The `notify` object: the schema has checked types and ranges; here the URL.
NotifyConfig parse_notify(const Reader& in, const json& j, const std::string& p) {
  NotifyConfig n;
  in.require_object(j, p);
  const std::string url = in.string(in.require(j, p, "webhook"), p + "/webhook");
  try {
    n.webhook = parse_webhook_url(url);
  } catch (const std::invalid_argument& e) {
    in.fail(p + "/webhook", e.what());
  }
  n.timeout_s = in.positive_or(j, p, "timeout_s", n.timeout_s);
  n.backoff_s = in.non_negative_or(j, p, "backoff_s", n.backoff_s);
  if (const auto it = j.find("retries"); it != j.end()) {
    if (!it->is_number_integer() || it->get<long long>() < 0 ||
        it->get<long long>() > max_notify_retries)
      in.fail(p + "/retries", "must be an integer from 0 to " + std::to_string(max_notify_retries));
    n.retries = it->get<int>();
  }
  if (const auto it = j.find("token"); it != j.end()) {
    n.token = in.string(*it, p + "/token");
    for (const char c : *n.token)
      if (c <= ' ' || c > '~')
        in.fail(p + "/token", "may hold only visible ASCII characters (no spaces)");
  }
  return n;
}

std::string number_text(double v) {
  std::ostringstream s;
  s.precision(10);
  s << v;
  return s.str();
}

// The largest value a register can hold: what a speed, acceleration or position in counts
// must fit.
double register_max(const RegisterMapProfile& profile, StageField field) {
  return profile.at(field).type == RegisterType::u16 ? 65535.0 : 2147483647.0;
}

// Speeds, accelerations and soft limits that the stage's registers cannot hold: the drive
// would be sent a truncated or wrapped value.
void check_registers(const Reader& in, const StageConfig& s, const std::string& p) {
  const auto fits = [&](StageField field, double value, const char* key, const char* unit) {
    if (!s.profile.has(field)) return;
    const RegisterField& f = s.profile.at(field);
    if (f.unit != FieldUnit::counts || f.scale != 1.0) {
      // The register holds rpm, ms per 1000 rpm or a scaled value: that must fit, and not be 0.
      RegisterMapProfile at_stage = s.profile;
      at_stage.counts_per_deg = s.counts_per_deg;
      try {
        if (at_stage.register_value(field, value * s.counts_per_deg) == 0)
          in.fail(p + "/" + key, number_text(value) + " " + unit + " is 0 " +
                                     std::string(name_of(f.unit)) + " in the " +
                                     std::string(name_of(field)) + " register");
      } catch (const ProfileError& e) {
        in.fail(p + "/" + key, number_text(value) + " " + unit + ": " + e.what());
      }
      return;
    }
    const double counts = std::round(value * s.counts_per_deg);
    const double max = register_max(s.profile, field);
    if (counts < 1 || counts > max)
      in.fail(p + "/" + key,
              number_text(value) + " " + unit + " x " + number_text(s.counts_per_deg) +
                  " counts/deg is " + number_text(counts) + " counts, which does not fit the " +
                  std::string(name_of(field)) + " register (1.." + number_text(max) + " counts)");
  };
  fits(StageField::speed, s.speed_deg_per_s, "speed_deg_per_s", "deg/s");
  fits(StageField::acceleration, s.acceleration_deg_per_s2, "acceleration_deg_per_s2", "deg/s^2");
  const bool u16 = s.profile.at(StageField::target).type == RegisterType::u16;
  for (int i = 0; i < 2; ++i) {
    const double counts = std::round(s.soft_limits_deg[i] * s.counts_per_deg);
    if (u16 ? (counts < 0 || counts > 65535) : std::abs(counts) > 2147483647.0)
      in.fail(p + "/soft_limits_deg/" + std::to_string(i),
              "the limit in counts does not fit the target register");
  }
}

// The `uncertainty_inputs` object (docs/calibration.md "Uncertainty budget"): the schema has
// checked types and ranges; here the defaults that depend on the rest of the config, and what the
// schema cannot say.
calibration::TypeBInputs parse_uncertainty_inputs(const Reader& in, const json* j,
                                                  const StageConfig& sweep) {
  calibration::TypeBInputs t;
  t.encoder_resolution_deg = 1.0 / sweep.counts_per_deg;
  t.stage_source = "bench config: stage \"" + sweep.name + "\" counts_per_deg " +
                   number_text(sweep.counts_per_deg) + " (one count)";
  if (!j) return t;
  const std::string p = "/uncertainty_inputs";
  in.require_object(*j, p);
  const auto source_of = [&](const json& o, const std::string& op, std::string fallback) {
    return o.contains("source") ? in.string(o.at("source"), op + "/source") : std::move(fallback);
  };
  if (const auto it = j->find("meter"); it != j->end()) {
    const std::string mp = p + "/meter";
    if (const auto i = it->find("interval"); i != it->end()) {
      const auto interval = calibration::spec_interval_from_name(in.string(*i, mp + "/interval"));
      if (!interval) in.fail(mp + "/interval", "must be \"24h\", \"90d\" or \"1y\"");
      t.meter_interval = *interval;
    }
    if (const auto a = it->find("accuracy"); a != it->end()) {
      const std::string ap = mp + "/accuracy";
      t.meter_accuracy = calibration::DcAccuracy{in.non_negative_or(*a, ap, "reading_fraction", 0),
                                                 in.non_negative_or(*a, ap, "range_fraction", 0)};
      if (!it->contains("source"))
        in.fail(mp + "/source",
                "a declared accuracy needs its source (a data sheet, a certificate)");
    }
    t.meter_source = source_of(*it, mp, t.meter_source);
  }
  if (const auto it = j->find("stage"); it != j->end()) {
    const std::string sp = p + "/stage";
    const bool declared = it->contains("encoder_resolution_deg");
    t.encoder_resolution_deg =
        in.positive_or(*it, sp, "encoder_resolution_deg", t.encoder_resolution_deg);
    t.angle_tolerance_deg = in.non_negative_or(*it, sp, "tolerance_deg", 0);
    t.angle_repeatability_deg = in.non_negative_or(*it, sp, "repeatability_deg", 0);
    t.stage_source = source_of(*it, sp, declared ? "bench config" : t.stage_source);
  }
  if (const auto it = j->find("levelling"); it != j->end()) {
    const std::string lp = p + "/levelling";
    t.levelling_bound_deg = in.non_negative_or(*it, lp, "bound_deg", 0);
    t.levelling_source = source_of(*it, lp, "bench config");
  }
  if (const auto it = j->find("gravity"); it != j->end()) {
    const std::string gp = p + "/gravity";
    const bool value = it->contains("value_m_s2"), latitude = it->contains("latitude_deg");
    if (value == latitude) in.fail(gp, "give exactly one of \"value_m_s2\" and \"latitude_deg\"");
    if (it->contains("height_m") && !latitude)
      in.fail(gp + "/height_m", "is used with latitude_deg only");
    const std::string source = source_of(*it, gp, "bench config");
    if (value) {
      t.local_gravity_m_s2 = in.number(it->at("value_m_s2"), gp + "/value_m_s2");
      t.gravity_source = source;
    } else {
      const double lat = in.number(it->at("latitude_deg"), gp + "/latitude_deg");
      const double height = in.number_or(*it, gp, "height_m", 0);
      t.local_gravity_m_s2 = calibration::normal_gravity_m_s2(lat, height);
      t.gravity_source = "normal gravity at " + number_text(lat) + " deg, " + number_text(height) +
                         " m (GRS 80; " + source + ")";
    }
    t.local_gravity_u_m_s2 = in.non_negative_or(*it, gp, "u_m_s2", 0);
  }
  if (const auto it = j->find("temperature"); it != j->end()) {
    const std::string tp = p + "/temperature";
    t.temperature_c = in.number(in.require(*it, tp, "value_c"), tp + "/value_c");
    t.temperature_u_c = in.non_negative_or(*it, tp, "u_c", 0);
    t.reference_temperature_c = in.number_or(*it, tp, "reference_c", t.reference_temperature_c);
    t.scale_tempco_per_k = in.non_negative_or(*it, tp, "scale_tempco_per_k", 0);
    t.bias_tempco_g_per_k = in.non_negative_or(*it, tp, "bias_tempco_g_per_k", 0);
    t.temperature_source = source_of(*it, tp, "bench config");
  }
  return t;
}

// Runs one part of the checks; a problem there is recorded and the next part goes on, so that
// one run reports the problems of every stage, meter and section.
template <class F>
void collect(std::vector<BenchConfigProblem>& problems, F&& check) {
  try {
    check();
  } catch (const BenchConfigError& e) {
    problems.insert(problems.end(), e.problems().begin(), e.problems().end());
  }
}

}  // namespace

BenchConfig parse_bench_config(std::string_view json_text, std::string_view source) {
  const Reader in{std::string(source)};
  json doc;
  try {
    doc = jsonio::parse(json_text);
  } catch (const jsonio::JsonInputError& e) {
    BenchConfigProblem problem{e.pointer(), "not valid JSON: " + e.reason(), e.line(), e.column()};
    // Valid JSON that calbench cannot hold is a bad value: say where it is in the document.
    if (e.too_deep() || e.number_overflow()) problem.line = problem.column = 0;
    throw BenchConfigError(std::string(source), {problem});
  }
  {
    std::vector<BenchConfigProblem> problems;
    for (jsonio::SchemaError& e : bench_schema().validate(doc))
      problems.push_back({std::move(e.pointer), std::move(e.reason)});
    if (!problems.empty()) throw BenchConfigError(std::string(source), std::move(problems));
  }
  std::vector<BenchConfigProblem> problems;
  BenchConfig cfg;
  cfg.source = std::string(source);
  cfg.schema = doc.at("schema").get<std::string>();
  cfg.name = doc.contains("name") ? in.string(doc.at("name"), "/name") : std::string();
  cfg.mains_frequency_hz = in.number_or(doc, "", "mains_frequency_hz", cfg.mains_frequency_hz);
  if (const auto it = doc.find("time_scale"); it != doc.end() && !it->is_null())
    cfg.time_scale = in.number(*it, "/time_scale");

  const json& stages = doc.at("stages");
  std::vector<StageConfig> parsed;
  std::set<std::string> names;
  for (std::size_t i = 0; i < stages.size(); ++i) {
    const std::string p = "/stages/" + std::to_string(i);
    collect(problems, [&] {
      StageConfig s = parse_stage(in, stages[i], p);
      check_registers(in, s, p);
      if (!names.insert(s.name).second) in.fail(p + "/name", "\"" + s.name + "\" is used twice");
      parsed.push_back(std::move(s));
    });
  }
  const json& meters = doc.at("meters");
  for (std::size_t i = 0; i < meters.size(); ++i) {
    const std::string p = "/meters/" + std::to_string(i);
    collect(problems, [&] {
      MeterConfig m = parse_meter(in, meters[i], p);
      if (!names.insert(m.name).second)
        in.fail(p + "/name", "\"" + m.name + "\" is used twice (stage and meter names are unique)");
      if (m.reference ? cfg.reference_meter_for(m.channel) : cfg.meter_for(m.channel))
        in.fail(p + "/channel", "channel read by two meters");
      cfg.meters.push_back(std::move(m));
    });
  }
  if (const auto it = doc.find("sensor_mount"); it != doc.end())
    collect(problems, [&] { cfg.sensor_mount = parse_mount(in, *it, "/sensor_mount"); });
  if (const auto it = doc.find("daemon"); it != doc.end())
    collect(problems, [&] { cfg.daemon = parse_daemon(in, *it, "/daemon"); });
  if (const auto it = doc.find("notify"); it != doc.end())
    collect(problems, [&] { cfg.notify = parse_notify(in, *it, "/notify"); });
  if (const auto it = doc.find("store"); it != doc.end())
    collect(problems, [&] { cfg.store = in.string(*it, "/store"); });
  if (const auto it = doc.find("environment"); it != doc.end() && !it->is_null())
    collect(problems, [&] {
      try {
        cfg.environment = parse_environment_config(*it, "/environment");
      } catch (const EnvironmentConfigProblem& e) {
        in.fail(e.pointer, e.reason);
      }
      if (names.contains(cfg.environment->name))
        in.fail("/environment/name",
                "\"" + cfg.environment->name + "\" is used twice (instrument names are unique)");
    });
  if (!problems.empty()) throw BenchConfigError(std::string(source), std::move(problems));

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
  if (const std::string why = calibration::check_kinematics(cfg.kinematics()); !why.empty()) {
    std::string where = "/stages/" + std::to_string(*sweep) + "/kinematics/axis";
    if (why.find("mount") != std::string::npos) where = "/sensor_mount";
    if (why.find("index") != std::string::npos)
      where = "/stages/" + std::to_string(1 - *sweep) + "/kinematics/axis";
    in.fail(where, why);
  }
  if (const auto it = doc.find("simulation"); it != doc.end() && !it->is_null())
    cfg.simulation = parse_simulation(in, *it, "/simulation", cfg.stages);
  if (cfg.simulation && !cfg.simulation->sensor.multisensor)
    for (std::size_t i = 0; i < cfg.meters.size(); ++i)
      if (cfg.meters[i].reference)
        in.fail("/meters/" + std::to_string(i) + "/channel",
                "a reference channel on a simulated bench needs simulation.multisensor (the "
                "elements it reads one of)");
  const auto inputs = doc.find("uncertainty_inputs");
  cfg.uncertainty_inputs_declared = inputs != doc.end();
  cfg.uncertainty_inputs = parse_uncertainty_inputs(
      in, cfg.uncertainty_inputs_declared ? &*inputs : nullptr, cfg.sweep_stage());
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
