#include "calbench/instruments/environment_config.hpp"

#include <cctype>
#include <cmath>
#include <nlohmann/json.hpp>

#include "calbench/instruments/uri.hpp"

namespace calbench::instruments {
namespace {

[[noreturn]] void problem(const std::string& pointer, const std::string& reason) {
  throw EnvironmentConfigProblem{pointer, reason};
}

double number_or(const nlohmann::json& j, const std::string& p, const char* key, double fallback) {
  const auto it = j.find(key);
  if (it == j.end()) return fallback;
  if (!it->is_number() || !std::isfinite(it->get<double>()))
    problem(p + "/" + key, "must be a number");
  return it->get<double>();
}

}  // namespace

EnvironmentConfig parse_environment_config(const nlohmann::json& j, const std::string& p) {
  if (!j.is_object()) problem(p, "must be an object");
  EnvironmentConfig c;
  if (const auto it = j.find("name"); it != j.end()) {
    const std::string name = it->is_string() ? it->get<std::string>() : "";
    if (name.empty()) problem(p + "/name", "must be a non-empty string");
    for (char ch : name)
      if (!(std::isalnum(static_cast<unsigned char>(ch)) || ch == '-' || ch == '_' || ch == '.'))
        problem(p + "/name", "\"" + name + "\" may hold only letters, digits, '-', '_' and '.'");
    c.name = name;
  }
  const auto endpoint = j.find("endpoint");
  if (endpoint == j.end() || !endpoint->is_string())
    problem(p + "/endpoint", "missing: a modbus-tcp:// or modbus-rtu:// URI");
  c.endpoint = endpoint->get<std::string>();
  try {
    (void)parse_modbus_uri(c.endpoint);
  } catch (const UriError& e) {
    problem(p + "/endpoint", e.what());
  }
  if (const auto it = j.find("profile"); it != j.end()) {
    try {
      c.profile = environment_profile_from_json(*it);
    } catch (const ProfileError& e) {
      problem(p + "/profile", e.what());
    }
  }
  if (const auto it = j.find("read_every_positions"); it != j.end()) {
    if (!it->is_number_unsigned()) problem(p + "/read_every_positions", "must be an integer >= 0");
    c.read_every_positions = it->get<std::size_t>();
  }
  if (const auto it = j.find("required"); it != j.end()) {
    if (!it->is_boolean()) problem(p + "/required", "must be true or false");
    c.required = it->get<bool>();
  }
  c.response_timeout_s = number_or(j, p, "response_timeout_s", c.response_timeout_s);
  if (!(c.response_timeout_s > 0)) problem(p + "/response_timeout_s", "must be > 0");
  // The bench's declaration of the transmitter's accuracy (its calibration certificate)
  // replaces the profile's.
  if (const auto it = j.find("temperature_accuracy_degc"); it != j.end()) {
    c.profile.temperature_accuracy_degc = number_or(j, p, "temperature_accuracy_degc", 0);
    const auto source = j.find("accuracy_source");
    if (source == j.end() || !source->is_string() || source->get<std::string>().empty())
      problem(p + "/accuracy_source", "must say where temperature_accuracy_degc comes from");
    c.profile.accuracy_source = source->get<std::string>();
  }
  return c;
}

SimEnvironmentOptions parse_sim_environment(const nlohmann::json& j, const std::string& p) {
  if (!j.is_object()) problem(p, "must be an object");
  SimEnvironmentOptions o;
  o.start_temperature_degc = number_or(j, p, "start_temperature_degc", o.start_temperature_degc);
  o.temperature_drift_degc_per_h =
      number_or(j, p, "temperature_drift_degc_per_h", o.temperature_drift_degc_per_h);
  o.temperature_wander_degc = number_or(j, p, "temperature_wander_degc", o.temperature_wander_degc);
  o.start_relative_humidity_pct =
      number_or(j, p, "start_relative_humidity_pct", o.start_relative_humidity_pct);
  o.humidity_drift_pct_per_h =
      number_or(j, p, "humidity_drift_pct_per_h", o.humidity_drift_pct_per_h);
  o.humidity_wander_pct = number_or(j, p, "humidity_wander_pct", o.humidity_wander_pct);
  o.wander_period_s = number_or(j, p, "wander_period_s", o.wander_period_s);
  if (!(o.wander_period_s > 0)) problem(p + "/wander_period_s", "must be > 0");
  o.temperature_noise_degc = number_or(j, p, "temperature_noise_degc", o.temperature_noise_degc);
  o.humidity_noise_pct = number_or(j, p, "humidity_noise_pct", o.humidity_noise_pct);
  if (o.temperature_noise_degc < 0) problem(p + "/temperature_noise_degc", "must be >= 0");
  if (o.humidity_noise_pct < 0) problem(p + "/humidity_noise_pct", "must be >= 0");
  return o;
}

}  // namespace calbench::instruments
