// The environment sensor's register map (decode, the built-in profiles with their sources, the
// JSON form) and its driver.
#include "calbench/instruments/environment_sensor.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <nlohmann/json.hpp>

namespace calbench::instruments {
namespace {

[[noreturn]] void fail(const std::string& what) {
  throw ProfileError("environment register map: " + what);
}

std::string hex(unsigned word) {
  char b[16];
  std::snprintf(b, sizeof b, "0x%04X", word);
  return b;
}

std::string number_text(double v) {
  char b[32];
  std::snprintf(b, sizeof b, "%.6g", v);
  return b;
}

// XY-MD02 (and its clones with an SHT20 or SHT40 element): FC04, temperature at input register
// 0x0001 signed in 0.1 degC, humidity at 0x0002 in 0.1 %RH; one FC04 request of 2 registers
// reads both (the manual's "continuous read" frame 01 04 00 01 00 02).
EnvironmentProfile make_xy_md02() {
  EnvironmentProfile p;
  p.name = "xy-md02";
  p.temperature = {RegisterTable::input, 0x0001, true, 0.1};
  p.humidity = ScaledRegister{RegisterTable::input, 0x0002, false, 0.1};
  p.min_temperature_degc = -40;
  p.max_temperature_degc = 125;
  p.temperature_accuracy_degc = 0.5;
  p.humidity_accuracy_pct = 3;
  p.accuracy_source =
      "XY-MD02 seller's manual, Parameters: temperature accuracy +/-0.5 degC (25 degC), humidity "
      "+/-3 %RH";
  const std::string manual =
      "XY-MD02 Modbus RTU RS485 SHT20 temperature humidity transmitter manual (Modbus command "
      "frames: 01 04 00 01 00 01 temperature, 0xFF33 = -20.5 degC signed; 01 04 00 02 00 01 "
      "humidity, 0x0222 = 54.6 %RH)";
  const std::string drivers =
      "public drivers: e-tinkers/Modbus-RTU examples/SHT20 (SHT20_TEMPERATURE 0x0001, "
      "SHT20_HUMIDITY 0x0002, input registers), arduino-libraries/ArduinoModbus PR 154 "
      "(ModbusRTUClientMD02TemperatureHumiditySensor: input registers 0x0001, 0x0002), "
      "nobrega8/mbmap-library maps/xy/xy-md02.mbmap.json (input 1 int16 x0.1, input 2 uint16 "
      "x0.1)";
  p.sources = {{"temperature", manual + "; " + drivers},
               {"humidity", manual + "; " + drivers},
               {"serial", "manual, Parameters: default address 1, 9600 baud, 8N1"}};
  p.factory_settings = "unit 1, 9600 baud 8N1";
  return p;
}

// Novus RHT-WM-485-LCD, RHT-DM-485-LCD, RHT-P10-485-LCD: holding registers (FC03) 7
// temperature and 8 relative humidity, both signed in tenths; the measurements read the
// "error value" (register 16, factory -9999) while the sensor has a fault.
EnvironmentProfile make_novus_rht485() {
  EnvironmentProfile p;
  p.name = "novus-rht-485";
  p.temperature = {RegisterTable::holding, 7, true, 0.1};
  p.humidity = ScaledRegister{RegisterTable::holding, 8, true, 0.1};
  p.failure_count = -9999;
  p.min_temperature_degc = -40;
  p.max_temperature_degc = 100;
  const std::string manual =
      "Novus RHT-WM-485-LCD / RHT-DM-485-LCD / RHT-P10-485-LCD instruction manual V1.0x E, "
      "chapter 6 (holding register table; sections 6.1, 6.2), as transcribed in "
      "nobrega8/mbmap-library maps/novus/rht-485-lcd.mbmap.json";
  p.sources = {{"temperature", manual + ": register 7, int16, one decimal (253 = 25.3), degC "
                                        "unless register 10 selects degF"},
               {"humidity", manual + ": register 8, int16, one decimal"},
               {"failure_count", manual + ": register 16 error value, factory -9999"},
               {"serial", manual + ": factory address 247, 1200 baud, even parity"}};
  p.accuracy_source = "not in the transcribed register map: declare it in the bench config";
  p.factory_settings = "unit 247, 1200 baud 8E1";
  return p;
}

std::int64_t json_int(const nlohmann::json& j, const std::string& key) {
  if (j.is_number_integer()) return j.get<std::int64_t>();
  if (j.is_string()) {
    const std::string s = j.get<std::string>();
    try {
      std::size_t used = 0;
      const long long v = std::stoll(s, &used, 0);  // base 0: "0x0001" and "1"
      if (used == s.size()) return v;
    } catch (const std::exception&) {
    }
  }
  fail("'" + key + "' must be an integer or a \"0x..\" string, got " + j.dump());
}

double json_number(const nlohmann::json& j, const std::string& key) {
  if (!j.is_number() || !std::isfinite(j.get<double>())) fail("'" + key + "' must be a number");
  return j.get<double>();
}

ScaledRegister register_from_json(const nlohmann::json& j, const std::string& key,
                                  ScaledRegister r) {
  if (!j.is_object()) fail("'" + key + "' must be an object or null");
  for (const auto& [name, value] : j.items()) {
    const std::string k = key + "/" + name;
    if (name == "table") {
      const std::string t = value.is_string() ? value.get<std::string>() : "";
      if (t == "input")
        r.table = RegisterTable::input;
      else if (t == "holding")
        r.table = RegisterTable::holding;
      else
        fail("'" + k + "' must be \"input\" (FC04) or \"holding\" (FC03)");
    } else if (name == "address") {
      const auto a = json_int(value, k);
      if (a < 0 || a > 0xFFFF) fail("'" + k + "' out of 0..65535");
      r.address = static_cast<std::uint16_t>(a);
    } else if (name == "signed") {
      if (!value.is_boolean()) fail("'" + k + "' must be true or false");
      r.is_signed = value.get<bool>();
    } else if (name == "scale") {
      r.scale = json_number(value, k);
    } else {
      fail("unknown key '" + k + "'");
    }
  }
  return r;
}

nlohmann::json register_json(const ScaledRegister& r) {
  return {{"table", std::string(name_of(r.table))},
          {"address", r.address},
          {"signed", r.is_signed},
          {"scale", r.scale}};
}

}  // namespace

std::string_view name_of(RegisterTable table) {
  return table == RegisterTable::input ? "input" : "holding";
}

double decode_scaled(const ScaledRegister& reg, std::uint16_t word) {
  const double count = reg.is_signed ? static_cast<double>(static_cast<std::int16_t>(word))
                                     : static_cast<double>(word);
  return count * reg.scale;
}

std::uint16_t encode_scaled(const ScaledRegister& reg, double value) {
  const double count = std::round(value / reg.scale);
  const double low = reg.is_signed ? -32768.0 : 0.0;
  const double high = reg.is_signed ? 32767.0 : 65535.0;
  if (!(count >= low && count <= high))
    throw ProfileError("environment register " + hex(reg.address) + ": " + number_text(value) +
                       " does not fit a " + (reg.is_signed ? "signed" : "unsigned") +
                       " register of scale " + number_text(reg.scale));
  return static_cast<std::uint16_t>(static_cast<std::int32_t>(count) & 0xFFFF);
}

void EnvironmentProfile::validate() const {
  const std::string where = "environment register map '" + name + "': ";
  const auto check = [&](const ScaledRegister& r, const char* what) {
    if (!(r.scale > 0) || !std::isfinite(r.scale))
      throw ProfileError(where + what + ".scale must be > 0");
  };
  check(temperature, "temperature");
  if (humidity) {
    check(*humidity, "humidity");
    if (humidity->table == temperature.table && humidity->address == temperature.address)
      throw ProfileError(where + "temperature and humidity are the same register " +
                         hex(temperature.address));
  }
  if (!(min_temperature_degc < max_temperature_degc))
    throw ProfileError(where + "range_degc must be [low, high] with low < high");
  if (temperature_accuracy_degc < 0 || humidity_accuracy_pct < 0)
    throw ProfileError(where + "an accuracy must be >= 0");
  if (failure_count) {
    const bool fits = temperature.is_signed ? *failure_count >= -32768 && *failure_count <= 32767
                                            : *failure_count >= 0 && *failure_count <= 65535;
    if (!fits) throw ProfileError(where + "failure_count does not fit the temperature register");
  }
}

const EnvironmentProfile& xy_md02_profile() {
  static const EnvironmentProfile p = make_xy_md02();
  return p;
}

const EnvironmentProfile& novus_rht485_profile() {
  static const EnvironmentProfile p = make_novus_rht485();
  return p;
}

std::vector<std::string> builtin_environment_profile_names() {
  return {"xy-md02", "novus-rht-485"};
}

EnvironmentProfile builtin_environment_profile(std::string_view name) {
  if (name == "xy-md02") return xy_md02_profile();
  if (name == "novus-rht-485") return novus_rht485_profile();
  throw ProfileError("unknown environment register map '" + std::string(name) +
                     "' (built in: xy-md02, novus-rht-485)");
}

EnvironmentProfile environment_profile_from_json(const nlohmann::json& j) {
  if (j.is_string()) return builtin_environment_profile(j.get<std::string>());
  if (!j.is_object()) fail("must be a profile name or an object");
  EnvironmentProfile p;
  p.name = "inline";
  if (const auto base = j.find("base"); base != j.end()) {
    if (!base->is_string()) fail("'base' must be a built-in profile's name");
    p = builtin_environment_profile(base->get<std::string>());
    p.name += "+inline";
  } else if (!j.contains("temperature")) {
    fail("an object without \"base\" needs \"temperature\"");
  }
  for (const auto& [key, value] : j.items()) {
    if (key == "base") continue;
    if (key == "name") {
      if (!value.is_string() || value.get<std::string>().empty())
        fail("'name' must be a non-empty string");
      p.name = value.get<std::string>();
    } else if (key == "temperature") {
      p.temperature = register_from_json(value, key, p.temperature);
    } else if (key == "humidity") {
      if (value.is_null())
        p.humidity.reset();
      else
        p.humidity = register_from_json(value, key, p.humidity.value_or(ScaledRegister{}));
    } else if (key == "failure_count") {
      if (value.is_null()) {
        p.failure_count.reset();
      } else {
        const auto v = json_int(value, key);
        if (v < -32768 || v > 65535) fail("'failure_count' out of -32768..65535");
        p.failure_count = static_cast<std::int32_t>(v);
      }
    } else if (key == "range_degc") {
      if (!value.is_array() || value.size() != 2) fail("'range_degc' must be [low, high]");
      p.min_temperature_degc = json_number(value[0], "range_degc/0");
      p.max_temperature_degc = json_number(value[1], "range_degc/1");
    } else if (key == "temperature_accuracy_degc") {
      p.temperature_accuracy_degc = json_number(value, key);
    } else if (key == "humidity_accuracy_pct") {
      p.humidity_accuracy_pct = json_number(value, key);
    } else if (key == "accuracy_source") {
      if (!value.is_string()) fail("'accuracy_source' must be a string");
      p.accuracy_source = value.get<std::string>();
    } else {
      fail("unknown key '" + key + "'");
    }
  }
  p.validate();
  return p;
}

nlohmann::json to_json(const EnvironmentProfile& p) {
  return {{"name", p.name},
          {"temperature", register_json(p.temperature)},
          {"humidity", p.humidity ? register_json(*p.humidity) : nlohmann::json(nullptr)},
          {"failure_count",
           p.failure_count ? nlohmann::json(*p.failure_count) : nlohmann::json(nullptr)},
          {"range_degc", {p.min_temperature_degc, p.max_temperature_degc}},
          {"temperature_accuracy_degc", p.temperature_accuracy_degc},
          {"humidity_accuracy_pct", p.humidity_accuracy_pct},
          {"accuracy_source", p.accuracy_source}};
}

std::vector<EnvironmentRead> environment_reads(const EnvironmentProfile& p) {
  const ScaledRegister& t = p.temperature;
  if (!p.humidity) return {{t.table, t.address, 1}};
  const ScaledRegister& h = *p.humidity;
  if (h.table == t.table && (h.address == t.address + 1 || t.address == h.address + 1))
    return {{t.table, std::min(t.address, h.address), 2}};
  return {{t.table, t.address, 1}, {h.table, h.address, 1}};
}

EnvironmentSensor::EnvironmentSensor(std::string name, const ModbusUri& uri,
                                     EnvironmentProfile profile, std::shared_ptr<ModbusLink> link)
    : name_(std::move(name)), uri_(uri), profile_(std::move(profile)), link_(std::move(link)) {
  profile_.validate();
}

std::string EnvironmentSensor::read_command() const {
  std::string command;
  for (const EnvironmentRead& r : environment_reads(profile_)) {
    command += std::string(command.empty() ? "" : ", ") + "read " + std::string(name_of(r.table)) +
               " " + hex(r.address);
    if (r.count > 1) command += "-" + hex(r.address + r.count - 1u);
  }
  return command + (profile_.humidity ? " (temperature, humidity)" : " (temperature)");
}

std::string EnvironmentSensor::describe() const {
  return profile_.name + " T/RH transmitter, unit " + std::to_string(uri_.unit) + " at " +
         link_key(uri_);
}

EnvironmentReading EnvironmentSensor::read() {
  const std::string what = "environment sensor '" + name_ + "' (unit " + std::to_string(uri_.unit) +
                           "): " + read_command();
  // Every register read, by table and address.
  std::map<std::pair<RegisterTable, std::uint16_t>, std::uint16_t> words;
  for (const EnvironmentRead& r : environment_reads(profile_)) {
    const std::vector<std::uint16_t> got =
        r.table == RegisterTable::input
            ? link_->read_input_registers(uri_.unit, r.address, r.count, what)
            : link_->read_registers(uri_.unit, r.address, r.count, what);
    for (std::uint16_t k = 0; k < r.count; ++k)
      words[{r.table, static_cast<std::uint16_t>(r.address + k)}] = got[k];
  }
  const auto value = [&](const ScaledRegister& reg, const char* quantity) {
    const std::uint16_t word = words.at({reg.table, reg.address});
    const std::int32_t count = reg.is_signed ? static_cast<std::int16_t>(word) : word;
    if (profile_.failure_count && count == *profile_.failure_count)
      throw EnvironmentSensorError(what + ": the transmitter reports a failed sensor (" + quantity +
                                       " register " + hex(reg.address) + " holds " +
                                       std::to_string(count) + ", the profile's failure count)",
                                   read_command());
    return decode_scaled(reg, word);
  };
  EnvironmentReading reading;
  reading.temperature_degc = value(profile_.temperature, "temperature");
  if (!(reading.temperature_degc >= profile_.min_temperature_degc &&
        reading.temperature_degc <= profile_.max_temperature_degc))
    throw EnvironmentSensorError(what + ": temperature " + number_text(reading.temperature_degc) +
                                     " degC is outside the transmitter's range " +
                                     number_text(profile_.min_temperature_degc) + ".." +
                                     number_text(profile_.max_temperature_degc) +
                                     " degC (register " + hex(profile_.temperature.address) + ")",
                                 read_command());
  if (profile_.humidity) {
    const double rh = value(*profile_.humidity, "humidity");
    if (!(rh >= 0 && rh <= 100))
      throw EnvironmentSensorError(what + ": relative humidity " + number_text(rh) +
                                       " % is outside 0..100 % (register " +
                                       hex(profile_.humidity->address) + ")",
                                   read_command());
    reading.relative_humidity_pct = rh;
  }
  return reading;
}

}  // namespace calbench::instruments
