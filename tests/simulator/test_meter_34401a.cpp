#include <gtest/gtest.h>

#include "calbench/simulator/meter_34401a.hpp"

using namespace calbench::simulator;

namespace {

struct Fixture {
  double value_v = 8.58;
  std::vector<SampleRequest> requests;
  Meter34401A meter;

  explicit Fixture(bool rs232, double scale = 1.0)
      : meter("dmm", options(rs232, scale), [this](const SampleRequest& r) {
          requests.push_back(r);
          return std::optional<SampleBatch>(
              SampleBatch{std::vector<double>(r.count, value_v), false});
        }) {}

  static Meter34401A::Options options(bool rs232, double scale) {
    Meter34401A::Options o;
    o.rs232 = rs232;
    o.mains_frequency_hz = 50;
    o.time = TimeScale{scale};
    return o;
  }

  // Sends a line at `now` and returns everything that is ready by `until`.
  std::string ask(const std::string& line, double now = 0, double until = 1e9) {
    meter.receive(line + "\n", now);
    return meter.take_output(until);
  }
};

}  // namespace

TEST(Meter34401A, IdnOnLanEndsWithLf) {
  Fixture f(false);
  EXPECT_EQ(f.ask("*IDN?"), "HEWLETT-PACKARD,34401A,0,11-5-2\n");
}

TEST(Meter34401A, Rs232RepliesEndWithCrLfAndNeedRemote) {
  Fixture f(true);
  EXPECT_EQ(f.ask("*IDN?"), "HEWLETT-PACKARD,34401A,0,11-5-2\r\n");
  EXPECT_EQ(f.ask("READ?"), "");  // local: error 550 and no reply
  EXPECT_TRUE(f.requests.empty());
  EXPECT_EQ(f.ask("SYST:ERR?"), "+550,\"Command not allowed in local\"\r\n");
  EXPECT_EQ(f.ask("SYST:REM"), "");
  EXPECT_EQ(f.ask("READ?"), "+8.58000000E+00\r\n");
  EXPECT_EQ(f.ask("SYST:ERR?"), "+0,\"No error\"\r\n");
  f.ask("SYST:LOC");
  EXPECT_EQ(f.ask("MEAS:VOLT:DC?"), "");
  EXPECT_EQ(f.ask("SYST:ERR?"), "+550,\"Command not allowed in local\"\r\n");
}

TEST(Meter34401A, UndefinedHeaderAndQueueOverflow) {
  Fixture f(false);
  f.ask("VOLT:BOGUS 3");
  EXPECT_EQ(f.ask("SYST:ERR?"), "-113,\"Undefined header\"\n");
  EXPECT_EQ(f.ask("SYST:ERR?"), "+0,\"No error\"\n");
  for (int i = 0; i < 25; ++i) f.ask("NOPE");
  ASSERT_EQ(f.meter.error_queue().size(), 20u);
  EXPECT_EQ(f.meter.error_queue().back().code, -350);
  EXPECT_EQ(f.ask("*RST"), "");
  EXPECT_EQ(f.meter.error_queue().size(), 20u);  // *RST keeps the queue
  for (int i = 0; i < 19; ++i) EXPECT_EQ(f.ask("SYST:ERR?"), "-113,\"Undefined header\"\n");
  EXPECT_EQ(f.ask("SYST:ERR?"), "-350,\"Too many errors\"\n");
  f.ask("NOPE");
  f.ask("*CLS");
  EXPECT_EQ(f.ask("SYST:ERR?"), "+0,\"No error\"\n");
}

TEST(Meter34401A, SettingsConflictDataStaleAndMemory) {
  Fixture f(false);
  f.ask("CONF:VOLT:DC DEF,0.1");
  EXPECT_EQ(f.ask("SYST:ERR?"), "-221,\"Settings conflict\"\n");
  EXPECT_EQ(f.ask("FETC?"), "");
  EXPECT_EQ(f.ask("SYST:ERR?"), "-230,\"Data stale\"\n");
  f.ask("SAMP:COUN 600");
  f.ask("INIT");
  EXPECT_EQ(f.ask("SYST:ERR?"), "+531,\"Insufficient memory\"\n");
  f.ask("SAMP:COUN 512");
  f.ask("ZERO:AUTO OFF");
  f.ask("VOLT:NPLC 0.02");
  f.ask("INIT");
  EXPECT_EQ(f.ask("SYST:ERR?"), "+0,\"No error\"\n");
  EXPECT_EQ(f.requests.back().count, 512u);
}

TEST(Meter34401A, LongAndShortFormsAndCompoundMessages) {
  Fixture f(false);
  f.ask("SENSe:VOLTage:DC:NPLCycles 1");
  EXPECT_EQ(f.ask("volt:nplc?"), "+1.00000000E+00\n");
  f.ask(":CONFigure:VOLTage:DC 10,3e-5");
  EXPECT_EQ(f.ask("VOLT:DC:RANG?;:VOLT:NPLC?;RANG:AUTO?"), "+1.00000000E+01;+1.00000000E+00;0\n");
  EXPECT_EQ(f.ask("*IDN?;SYST:ERR?"), "HEWLETT-PACKARD,34401A,0,11-5-2;+0,\"No error\"\n");
  EXPECT_EQ(f.ask("CONF?"), "\"VOLT +1.00000000E+01,+3.00000000E-05\"\n");
  f.ask("TRIGger:SOURce BUS;DEL 0.01;:SAMPle:COUNt 4");
  f.ask("VOLT:RANG 1;NPLC 0.2");  // relative header after ';'
  EXPECT_EQ(f.ask("VOLT:RANG?;NPLC?"), "+1.00000000E+00;+2.00000000E-01\n");
  EXPECT_EQ(f.ask("TRIG:SOUR?;TRIG:DEL?;SAMP:COUN?"), "BUS;+1.00000000E-02;+4\n");
  f.ask("DISP:TEXT 'HELLO WORLD 123'");
  EXPECT_EQ(f.meter.display_text(), "HELLO WORLD ");
  EXPECT_EQ(f.ask("*OPC?"), "1\n");
}

TEST(Meter34401A, IntegrationTimeFollowsNplcMainsAndAutozero) {
  Fixture f(false, 1.0);
  f.ask("*RST");  // NPLC 10, autozero on, auto delay 1.5 ms
  EXPECT_DOUBLE_EQ(f.meter.integration_time_s(), 0.2);
  EXPECT_NEAR(f.meter.reading_period_s(), 0.0015 + 2 * 0.2, 1e-12);
  f.ask("SAMP:COUN 3");
  f.meter.receive("READ?\n", 10.0);
  EXPECT_EQ(f.meter.take_output(10.0 + 3 * 0.4015 - 1e-6), "");
  EXPECT_EQ(f.meter.take_output(10.0 + 3 * 0.4015 + 1e-6),
            "+8.58000000E+00,+8.58000000E+00,+8.58000000E+00\n");
  EXPECT_DOUBLE_EQ(f.requests.back().integration_time_s, 0.2);
  f.ask("ZERO:AUTO OFF");
  EXPECT_NEAR(f.meter.reading_period_s(), 0.0015 + 0.2, 1e-12);
}

TEST(Meter34401A, InterruptedQueryIsMinus410) {
  Fixture f(false, 1.0);
  f.meter.receive("READ?\n", 0);
  f.meter.receive("*IDN?\n", 0.01);  // before the reading is done
  EXPECT_EQ(f.meter.take_output(100), "HEWLETT-PACKARD,34401A,0,11-5-2\n");
  EXPECT_EQ(f.ask("SYST:ERR?", 100), "-410,\"Query INTERRUPTED\"\n");
}

TEST(Meter34401A, InitFetchAndOverload) {
  Fixture f(false, 1.0);
  f.ask("SAMP:COUN 2");
  f.meter.receive("INIT\n", 0);
  f.meter.receive("FETC?\n", 0);
  EXPECT_EQ(f.meter.take_output(0.5), "");
  EXPECT_EQ(f.meter.take_output(0.81), "+8.58000000E+00,+8.58000000E+00\n");
  f.ask("VOLT:RANG 1");
  EXPECT_EQ(f.ask("SAMP:COUN 1;READ?", 1), "+9.90000000E+37\n");
  f.value_v = -5.0;
  EXPECT_EQ(f.ask("READ?", 2), "-9.90000000E+37\n");
  EXPECT_EQ(f.ask("SYST:ERR?", 3), "+0,\"No error\"\n");  // overload is not an error
  f.ask("VOLT:RANG:AUTO ON");
  EXPECT_EQ(f.ask("READ?", 4), "-5.00000000E+00\n");
}

TEST(Meter34401A, ReadingsAreQuantisedToTheResolution) {
  Fixture f(false, 0);
  f.value_v = 8.5812345678;
  f.ask("CONF:VOLT:DC 10,1e-4");  // NPLC 0.2: 1e-5 of 10 V
  EXPECT_EQ(f.ask("READ?"), "+8.58120000E+00\n");
  f.ask("VOLT:NPLC 100");  // 3e-7 of 10 V = 3 uV steps
  EXPECT_EQ(f.ask("READ?"), "+8.58123600E+00\n");
}

TEST(Meter34401A, DeviceClearDropsThePendingReply) {
  Fixture f(true, 1.0);
  f.ask("SYST:REM");
  f.meter.receive("READ?\n", 0);
  f.meter.receive(std::string(1, '\x03'), 0.01);
  EXPECT_EQ(f.meter.take_output(100), "");
  EXPECT_EQ(f.ask("SYST:ERR?", 100), "+0,\"No error\"\r\n");
}

TEST(Meter34401A, BusTriggerInitTrgFetchAndDeadlock) {
  Fixture f(false, 0);
  f.ask("TRIG:SOUR BUS;:SAMP:COUN 2");
  EXPECT_EQ(f.ask("READ?"), "");
  EXPECT_EQ(f.ask("SYST:ERR?"), "-214,\"Trigger deadlock\"\n");
  f.ask("INIT");
  EXPECT_TRUE(f.requests.empty());  // waits for the trigger
  f.ask("*TRG");
  ASSERT_EQ(f.requests.size(), 1u);
  EXPECT_EQ(f.ask("FETC?"), "+8.58000000E+00,+8.58000000E+00\n");
  EXPECT_EQ(f.ask("DATA:POIN?"), "+2\n");
  EXPECT_EQ(f.ask("SYST:ERR?"), "+0,\"No error\"\n");
}

TEST(Meter34401A, StatisticsOverTheReadings) {
  Fixture f(false, 0);
  f.ask("CALC:FUNC AVER;:CALC:STAT ON;:SAMP:COUN 3");
  f.ask("READ?");
  f.value_v = 8.0;
  f.ask("READ?");
  EXPECT_EQ(f.ask("CALC:AVER:COUN?"), "+6\n");
  EXPECT_EQ(f.ask("CALC:AVER:MIN?;MAX?"), "+8.00000000E+00;+8.58000000E+00\n");
  EXPECT_EQ(f.ask("CALC:AVER:AVER?"), "+8.29000000E+00\n");
}
