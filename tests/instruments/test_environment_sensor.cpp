// The environment sensor's register map (the decode of scaled signed and unsigned registers, the
// requests, the JSON form, the bench config's `environment`) and its driver against an
// independent peer: Debian's python3-pymodbus serving the XY-MD02 and Novus RHT register maps
// (tests/instruments/pymodbus_th_server.py).
#include <gtest/gtest.h>

#include <nlohmann/json.hpp>

#include "calbench/instruments/bench_config.hpp"
#include "calbench/instruments/environment_sensor.hpp"
#include "pymodbus_peer.hpp"
#include "sim_bench_json.hpp"

namespace ci = calbench::instruments;
using nlohmann::json;

TEST(EnvironmentRegisters, DecodeSignedAndUnsignedWithScale) {
  const ci::ScaledRegister t{ci::RegisterTable::input, 1, true, 0.1};
  // The XY-MD02 manual's examples: 0x0131 is 30.5 degC, 0xFF33 is -20.5 degC (signed).
  EXPECT_DOUBLE_EQ(ci::decode_scaled(t, 0x0131), 30.5);
  EXPECT_DOUBLE_EQ(ci::decode_scaled(t, 0xFF33), -20.5);
  const ci::ScaledRegister h{ci::RegisterTable::input, 2, false, 0.1};
  EXPECT_DOUBLE_EQ(ci::decode_scaled(h, 0x0222), 54.6);
  EXPECT_DOUBLE_EQ(ci::decode_scaled(h, 0xFF33), 6533.1);  // unsigned: no sign
  const ci::ScaledRegister hundredths{ci::RegisterTable::holding, 0, true, 0.01};
  EXPECT_DOUBLE_EQ(ci::decode_scaled(hundredths, 0xFFFF), -0.01);
}

TEST(EnvironmentRegisters, EncodeRoundsAndRefusesWhatDoesNotFit) {
  const ci::ScaledRegister t{ci::RegisterTable::input, 1, true, 0.1};
  EXPECT_EQ(ci::encode_scaled(t, -20.5), 0xFF33);
  EXPECT_EQ(ci::encode_scaled(t, 23.04), 230);
  EXPECT_EQ(ci::encode_scaled(t, 23.06), 231);
  EXPECT_THROW(ci::encode_scaled(t, 3300.0), ci::ProfileError);
  const ci::ScaledRegister h{ci::RegisterTable::input, 2, false, 0.1};
  EXPECT_THROW(ci::encode_scaled(h, -0.5), ci::ProfileError);
  for (double v : {-40.0, -0.1, 0.0, 22.8, 99.9})
    EXPECT_NEAR(ci::decode_scaled(t, ci::encode_scaled(t, v)), v, 1e-9) << v;
}

TEST(EnvironmentRegisters, ConsecutiveRegistersOfOneTableAreOneRequest) {
  EXPECT_EQ(ci::environment_reads(ci::xy_md02_profile()),
            (std::vector<ci::EnvironmentRead>{{ci::RegisterTable::input, 1, 2}}));
  EXPECT_EQ(ci::environment_reads(ci::novus_rht485_profile()),
            (std::vector<ci::EnvironmentRead>{{ci::RegisterTable::holding, 7, 2}}));
  ci::EnvironmentProfile split = ci::xy_md02_profile();
  split.humidity->table = ci::RegisterTable::holding;
  EXPECT_EQ(ci::environment_reads(split),
            (std::vector<ci::EnvironmentRead>{{ci::RegisterTable::input, 1, 1},
                                              {ci::RegisterTable::holding, 2, 1}}));
  split.humidity.reset();
  EXPECT_EQ(ci::environment_reads(split),
            (std::vector<ci::EnvironmentRead>{{ci::RegisterTable::input, 1, 1}}));
}

TEST(EnvironmentProfiles, EveryBuiltInRegisterCitesItsSource) {
  for (const std::string& name : ci::builtin_environment_profile_names()) {
    const ci::EnvironmentProfile p = ci::builtin_environment_profile(name);
    EXPECT_EQ(p.name, name);
    EXPECT_NO_THROW(p.validate());
    EXPECT_FALSE(p.sources.at("temperature").empty()) << name;
    if (p.humidity) {
      EXPECT_FALSE(p.sources.at("humidity").empty()) << name;
    }
    if (p.failure_count) {
      EXPECT_FALSE(p.sources.at("failure_count").empty()) << name;
    }
    EXPECT_FALSE(p.accuracy_source.empty()) << name;
  }
  EXPECT_THROW(ci::builtin_environment_profile("sht31"), ci::ProfileError);
}

TEST(EnvironmentProfiles, JsonFormWithBaseOverridesAndErrorsNamingTheKey) {
  const ci::EnvironmentProfile p = ci::environment_profile_from_json(json::parse(R"({
      "base": "xy-md02", "temperature": {"address": "0x0010", "scale": 0.01},
      "humidity": null, "temperature_accuracy_degc": 0.2, "accuracy_source": "cert 123"})"));
  EXPECT_EQ(p.temperature.address, 0x0010);
  EXPECT_EQ(p.temperature.table, ci::RegisterTable::input);  // kept from the base
  EXPECT_DOUBLE_EQ(p.temperature.scale, 0.01);
  EXPECT_FALSE(p.humidity);
  EXPECT_DOUBLE_EQ(p.temperature_accuracy_degc, 0.2);
  // The JSON form reads back as the same map.
  ci::EnvironmentProfile again = ci::environment_profile_from_json(ci::to_json(p));
  again.sources = p.sources;
  again.factory_settings = p.factory_settings;
  EXPECT_EQ(again, p);
  const auto error_of = [](const char* text) {
    try {
      (void)ci::environment_profile_from_json(json::parse(text));
    } catch (const ci::ProfileError& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  EXPECT_NE(error_of(R"({"base": "xy-md02", "temperature": {"table": "coil"}})")
                .find("'temperature/table' must be \"input\" (FC04) or \"holding\" (FC03)"),
            std::string::npos);
  EXPECT_NE(error_of(R"({"base": "xy-md02", "humidity": {"address": 1}})").find("same register"),
            std::string::npos);
  EXPECT_NE(error_of(R"({"humidity": {"address": 2}})").find("needs \"temperature\""),
            std::string::npos);
  EXPECT_NE(error_of(R"({"base": "xy-md02", "colour": 1})").find("unknown key 'colour'"),
            std::string::npos);
}

TEST(EnvironmentConfig, TheBenchConfigsEnvironmentObject) {
  json bench = sim_bench();
  bench["environment"] = {{"name", "room"},
                          {"endpoint", "modbus-rtu:///dev/ttyUSB1?baud=9600&parity=none&unit=1"},
                          {"profile", "novus-rht-485"},
                          {"read_every_positions", 6},
                          {"required", false},
                          {"temperature_accuracy_degc", 0.3},
                          {"accuracy_source", "certificate T-42"}};
  const ci::BenchConfig c = ci::parse_bench_config(bench.dump(), "b.json");
  ASSERT_TRUE(c.environment);
  EXPECT_EQ(c.environment->name, "room");
  EXPECT_EQ(c.environment->profile.name, "novus-rht-485");
  EXPECT_EQ(c.environment->read_every_positions, 6u);
  EXPECT_FALSE(c.environment->required);
  EXPECT_DOUBLE_EQ(c.environment->profile.temperature_accuracy_degc, 0.3);
  EXPECT_EQ(c.environment->profile.accuracy_source, "certificate T-42");
  // Without the object: no sensor.
  EXPECT_FALSE(ci::parse_bench_config(sim_bench().dump(), "b.json").environment);
}

TEST(EnvironmentConfig, BadEnvironmentObjectsNameTheField) {
  const auto problem = [](const json& environment) {
    json bench = sim_bench();
    bench["environment"] = environment;
    try {
      (void)ci::parse_bench_config(bench.dump(), "b.json");
    } catch (const ci::BenchConfigError& e) {
      return std::string(e.what());
    }
    return std::string("accepted");
  };
  EXPECT_NE(problem({{"endpoint", "tcp://127.0.0.1:5025"}}).find("/environment/endpoint"),
            std::string::npos);
  EXPECT_NE(problem({{"name", "sweep"}, {"endpoint", "modbus-tcp://127.0.0.1:502"}})
                .find("/environment/name: \"sweep\" is used twice"),
            std::string::npos);
  EXPECT_NE(problem({{"endpoint", "modbus-tcp://127.0.0.1:502"}, {"profile", "sht31"}})
                .find("/environment/profile"),
            std::string::npos);
  EXPECT_NE(
      problem({{"endpoint", "modbus-tcp://127.0.0.1:502"}, {"temperature_accuracy_degc", 0.2}})
          .find("/environment/accuracy_source"),
      std::string::npos);
  EXPECT_NE(problem({{"profile", "xy-md02"}}).find("/environment"), std::string::npos);
}

namespace {

class PymodbusTransmitter : public ::testing::Test {
 protected:
  void SetUp() override { peer_.start("pymodbus_th_server.py", "1,2"); }
  void TearDown() override { peer_.stop(); }
  ci::EnvironmentSensor sensor(int unit, const ci::EnvironmentProfile& profile) {
    const ci::ModbusUri uri = peer_.uri(unit);
    return ci::EnvironmentSensor("room", uri, profile, std::make_shared<ci::ModbusLink>(uri));
  }
  calbench::test::PymodbusPeer peer_;
};

}  // namespace

TEST_F(PymodbusTransmitter, XyMd02ReadsItsInputRegisters) {
  ci::EnvironmentSensor s = sensor(1, ci::xy_md02_profile());
  const ci::EnvironmentReading r = s.read();
  EXPECT_DOUBLE_EQ(r.temperature_degc, -20.5);
  ASSERT_TRUE(r.relative_humidity_pct);
  EXPECT_DOUBLE_EQ(*r.relative_humidity_pct, 54.6);
  EXPECT_EQ(s.read_command(), "read input 0x0001-0x0002 (temperature, humidity)");
}

TEST_F(PymodbusTransmitter, NovusReadsItsHoldingRegisters) {
  ci::EnvironmentSensor s = sensor(1, ci::novus_rht485_profile());
  const ci::EnvironmentReading r = s.read();
  EXPECT_DOUBLE_EQ(r.temperature_degc, 25.3);
  EXPECT_DOUBLE_EQ(r.relative_humidity_pct.value_or(0), 45.6);
}

TEST_F(PymodbusTransmitter, AFailedElementIsAnErrorNamingTheRegister) {
  ci::EnvironmentSensor s = sensor(2, ci::novus_rht485_profile());
  try {
    (void)s.read();
    FAIL() << "a failed sensor read as a measurement";
  } catch (const ci::EnvironmentSensorError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("environment sensor 'room'"), std::string::npos) << what;
    EXPECT_NE(what.find("failed sensor"), std::string::npos) << what;
    EXPECT_NE(what.find("register 0x0007 holds -9999"), std::string::npos) << what;
  }
  // The XY-MD02 map has no failure code: -9999 counts are -999.9 degC, outside its range.
  ci::EnvironmentSensor xy = sensor(2, ci::xy_md02_profile());
  try {
    (void)xy.read();
    FAIL() << "-999.9 degC read as a measurement";
  } catch (const ci::EnvironmentSensorError& e) {
    EXPECT_NE(std::string(e.what()).find("outside the transmitter's range"), std::string::npos);
  }
}

TEST_F(PymodbusTransmitter, ARegisterTheTransmitterLacksIsAModbusException) {
  ci::EnvironmentProfile p = ci::xy_md02_profile();
  p.temperature.address = 0x0030;
  p.humidity->address = 0x0031;
  ci::EnvironmentSensor s = sensor(1, p);
  EXPECT_THROW((void)s.read(), ci::ModbusExceptionError);
}
