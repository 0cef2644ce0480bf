// An environment sensor: a Modbus temperature / relative-humidity transmitter (the common RS-485
// T/RH transmitters, RTU or TCP through a gateway) read through a declarative register map.
// Each quantity is one register: its table (input registers, FC04, or holding registers, FC03),
// address, signedness and scale (the unit per count, 0.1 for tenths of a degree). The driver
// reads the quantities in as few requests as the map allows (consecutive registers of one table
// in one request); the simulator serves its registers from the same map. config/README.md lists
// the built-in profiles and what each was checked against.
#pragma once

#include <cstdint>
#include <map>
#include <memory>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "calbench/instruments/errors.hpp"
#include "calbench/instruments/modbus_link.hpp"
#include "calbench/instruments/register_map.hpp"
#include "calbench/instruments/uri.hpp"

namespace calbench::instruments {

// The transmitter answered, but what it reports is no measurement: the value its profile names
// as the sensor's failure code (Novus: -9999), or a value outside the profile's range. Not
// transient: a failed sensor element does not heal on a retry.
class EnvironmentSensorError : public InstrumentError {
 public:
  using InstrumentError::InstrumentError;
};

enum class RegisterTable { input, holding };    // FC04, FC03
std::string_view name_of(RegisterTable table);  // "input" "holding"

// One register holding a quantity: value = count x scale (count signed or unsigned 16 bits).
struct ScaledRegister {
  RegisterTable table = RegisterTable::input;
  std::uint16_t address = 0;
  bool is_signed = true;
  double scale = 0.1;  // the quantity's unit per count
  bool operator==(const ScaledRegister&) const = default;
};

// The count of a register as the quantity it holds, and back (the simulator's side: rounded to
// the nearest count; ProfileError when the value does not fit 16 bits of that signedness).
double decode_scaled(const ScaledRegister& reg, std::uint16_t word);
std::uint16_t encode_scaled(const ScaledRegister& reg, double value);

struct EnvironmentProfile {
  std::string name;
  ScaledRegister temperature;              // degC
  std::optional<ScaledRegister> humidity;  // %RH; nullopt: a temperature-only transmitter
  // A count the transmitter reports in a measurement register while its sensor element has
  // failed (Novus RHT: -9999, its "error value" register's factory setting); nullopt: none.
  std::optional<std::int32_t> failure_count;
  // The measuring ranges: a value outside is an EnvironmentSensorError.
  double min_temperature_degc = -40, max_temperature_degc = 100;
  // The transmitter's accuracy, +/- (a rectangular bound), and where it is stated; 0: not
  // stated, and the budget takes the resolution alone (the bench config may declare it).
  double temperature_accuracy_degc = 0;
  double humidity_accuracy_pct = 0;
  std::string accuracy_source;
  // Where each register's address and meaning come from, by "temperature", "humidity",
  // "failure_count", "serial": the built-in profiles cite one for each. Not in the JSON form.
  std::map<std::string, std::string> sources;
  // The transmitter's factory serial settings and unit, for the docs and `calbench bench`.
  std::string factory_settings;

  void validate() const;  // ProfileError naming the profile and what is inconsistent
  bool operator==(const EnvironmentProfile&) const = default;
};

const EnvironmentProfile& xy_md02_profile();       // "xy-md02": SHT20 / SHT40 transmitters
const EnvironmentProfile& novus_rht485_profile();  // "novus-rht-485": RHT-WM/DM/P10-485-LCD
std::vector<std::string> builtin_environment_profile_names();
EnvironmentProfile builtin_environment_profile(std::string_view name);  // ProfileError: unknown

// A profile from a bench config: a built-in's name (a JSON string), or an object; an object with
// "base" starts from that built-in and overrides what it lists:
// {"name": "...", "base": "xy-md02",
//  "temperature": {"table": "input"|"holding", "address": 1, "signed": true, "scale": 0.1},
//  "humidity": {...} or null, "failure_count": -9999 or null,
//  "range_degc": [-40, 100], "temperature_accuracy_degc": 0.5, "humidity_accuracy_pct": 3,
//  "accuracy_source": "..."}
// Addresses may be numbers or strings "0x0001". Errors (ProfileError) name the JSON key.
EnvironmentProfile environment_profile_from_json(const nlohmann::json& json);
nlohmann::json to_json(const EnvironmentProfile& profile);

// One read request: `count` consecutive registers of one table from `address`.
struct EnvironmentRead {
  RegisterTable table = RegisterTable::input;
  std::uint16_t address = 0;
  std::uint16_t count = 1;
  bool operator==(const EnvironmentRead&) const = default;
};
// The requests that read every quantity of the profile: one when they are consecutive
// registers of one table (XY-MD02: FC04 0x0001, 2 registers), else one per quantity.
std::vector<EnvironmentRead> environment_reads(const EnvironmentProfile& profile);

struct EnvironmentReading {
  double temperature_degc = 0;
  std::optional<double> relative_humidity_pct;
  bool operator==(const EnvironmentReading&) const = default;
};

class EnvironmentSensor {
 public:
  // `link` is the Modbus link of `uri` (shared with the stages on one RS-485 line).
  EnvironmentSensor(std::string name, const ModbusUri& uri, EnvironmentProfile profile,
                    std::shared_ptr<ModbusLink> link);

  // Reads every quantity. LinkError (link lost, reconnects failed), ModbusExceptionError, or
  // EnvironmentSensorError (a failure code, a value outside the range), each naming the sensor,
  // the register and the request.
  EnvironmentReading read();
  // The request read() makes, as the journal names it: "read input 0x0001-0x0002 (temperature,
  // humidity)".
  std::string read_command() const;
  void close() noexcept { link_->close(); }
  std::string describe() const;  // "xy-md02 T/RH transmitter, unit 1 at modbus-tcp://..."
  const std::string& name() const { return name_; }
  const EnvironmentProfile& profile() const { return profile_; }
  const std::shared_ptr<ModbusLink>& link() const { return link_; }

 private:
  std::string name_;
  ModbusUri uri_;
  EnvironmentProfile profile_;
  std::shared_ptr<ModbusLink> link_;
};

}  // namespace calbench::instruments
