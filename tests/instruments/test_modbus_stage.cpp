// The Modbus stage driver against the fake libmodbus stage server, over loopback TCP and over
// an RTU pseudo-terminal pair, with both built-in profiles.
#include <gtest/gtest.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <limits>
#include <thread>

#include "calbench/instruments/errors.hpp"
#include "calbench/instruments/modbus_stage.hpp"
#include "fake_stage.hpp"

namespace ci = calbench::instruments;
using calbench::test::FakeStage;

namespace {

struct StageCase {
  FakeStage::Link link;
  const char* profile;
  const char* name;
};

ci::StageOptions fast_options() {
  ci::StageOptions o;
  o.speed_deg_per_s = 360.0;
  o.acceleration_deg_per_s2 = 3600.0;
  o.tolerance_deg = 0.01;
  o.move_margin_s = 0.5;
  o.home_timeout_s = 5.0;
  o.max_poll = std::chrono::milliseconds(20);
  o.link.response_timeout = std::chrono::milliseconds(300);
  o.link.reconnect_delay = std::chrono::milliseconds(50);
  return o;
}

double since_s(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
}

class StageLink : public ::testing::TestWithParam<StageCase> {
 protected:
  ci::RegisterMapProfile profile = ci::builtin_profile(GetParam().profile);
  FakeStage fake{GetParam().link, profile};
  ci::ModbusStage stage{"sweep", ci::parse_modbus_uri(fake.uri(1)), profile, fast_options()};
  bool has_homed_bit() const { return profile.status_bits.homed.has_value(); }
  std::int64_t counts(double deg) const { return std::llround(deg * profile.counts_per_deg); }
};

}  // namespace

TEST_P(StageLink, HomeThenMoveAbsolute) {
  stage.home();
  EXPECT_NEAR(stage.position_deg(), 0.0, 1e-9);
  auto r = stage.move_to(45.0);
  EXPECT_EQ(r.attempts, 1);
  EXPECT_NEAR(r.position_deg, 45.0, 0.01);
  EXPECT_EQ(fake.position_counts(1), counts(45.0));
  r = stage.move_to(-30.5);  // negative: two's complement across two registers
  EXPECT_NEAR(r.position_deg, -30.5, 0.01);
  EXPECT_EQ(fake.position_counts(1), counts(-30.5));
  EXPECT_GE(r.elapsed_s, 75.5 / 360.0 * 0.9);
  const auto s = stage.read_state();
  EXPECT_EQ(s.status.in_position, true);
  EXPECT_EQ(s.status.moving, false);
  EXPECT_EQ(s.alarm_code, 0);
  if (has_homed_bit()) {
    EXPECT_EQ(s.status.homed, true);
  }
  stage.home();  // back from -30.5
  EXPECT_EQ(fake.position_counts(1), 0);
}

TEST_P(StageLink, ZeroLengthMoveCompletes) {
  stage.home();
  const auto r = stage.move_to(0.0);
  EXPECT_EQ(r.attempts, 1);
  EXPECT_NEAR(r.position_deg, 0.0, 1e-9);
}

TEST_P(StageLink, SoftLimitsRejectBeforeAnythingIsSent) {
  ci::StageOptions o = fast_options();
  o.min_deg = -10.0;
  o.max_deg = 10.0;
  ci::ModbusStage limited("index", ci::parse_modbus_uri(fake.uri(1)), profile, o);
  const int writes = fake.writes();
  try {
    (void)limited.move_to(20.0);
    FAIL();
  } catch (const ci::SoftLimitError& e) {
    EXPECT_NE(std::string(e.what()).find("index"), std::string::npos);
    EXPECT_NE(std::string(e.what()).find("20.0000 deg"), std::string::npos) << e.what();
  }
  EXPECT_THROW((void)limited.move_to(std::nan("")), ci::SoftLimitError);
  EXPECT_EQ(fake.writes(), writes);
  EXPECT_EQ(fake.requests(), 0);
}

TEST_P(StageLink, AlarmIsAnErrorNamingStageRegisterAndCode) {
  stage.home();
  fake.raise_alarm(1, 2);
  try {
    (void)stage.move_to(10.0);
    FAIL();
  } catch (const ci::StageAlarmError& e) {
    EXPECT_EQ(e.code(), 2);
    EXPECT_EQ(e.address(), profile.at(ci::StageField::alarm).address);
    const std::string what = e.what();
    EXPECT_NE(what.find("stage 'sweep'"), std::string::npos) << what;
    char reg[40];
    std::snprintf(reg, sizeof reg, "register 0x%04X (alarm)", unsigned(e.address()));
    EXPECT_NE(what.find(reg), std::string::npos) << what;
  }
  stage.reset_alarm();
  EXPECT_EQ(fake.alarm_code(1), 0);
  EXPECT_NEAR(stage.move_to(10.0).position_deg, 10.0, 0.01);
}

TEST_P(StageLink, ModbusExceptionNamesStageRegisterAndCode) {
  stage.home();
  fake.set_exception_on_next_write(4);
  try {
    (void)stage.move_to(10.0);
    FAIL();
  } catch (const ci::ModbusExceptionError& e) {
    EXPECT_EQ(e.code(), 4);
    EXPECT_EQ(e.address(), profile.move_writes(0, 1, 1).front().address);
    const std::string what = e.what();
    EXPECT_NE(what.find("stage 'sweep'"), std::string::npos) << what;
    EXPECT_NE(what.find("server device failure"), std::string::npos) << what;
  }
  // A write to a read-only register: exception 2.
  const auto& pos = profile.at(ci::StageField::position);
  const std::vector<std::uint16_t> words{0, 0};
  try {
    stage.link()->write_registers(1, pos.address, words, "test: writing position");
    FAIL();
  } catch (const ci::ModbusExceptionError& e) {
    EXPECT_EQ(e.code(), 2);
    EXPECT_NE(std::string(e.what()).find("illegal data address"), std::string::npos);
  }
}

TEST_P(StageLink, StallTimesOutAndStops) {
  stage.home();
  fake.set_stall(1, true);
  const auto t0 = std::chrono::steady_clock::now();
  try {
    (void)stage.move_to(90.0);
    FAIL();
  } catch (const ci::StageTimeoutError& e) {
    // Names the register and says the time as people read it: "within 0.85 s", not 0.850000.
    EXPECT_NE(std::string(e.what()).find("move to 90.0000 deg (target register 0x"),
              std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("did not reach it within 850 ms (attempt 1)"),
              std::string::npos)
        << e.what();
  }
  // timeout = 90/360 + 360/3600 + 0.5 = 0.85 s
  EXPECT_GE(since_s(t0), 0.85);
  EXPECT_LT(since_s(t0), 4.0);
  EXPECT_EQ(stage.read_state().status.moving, false);  // the driver sent stop
}

TEST_P(StageLink, MissIsRetriedWithinBound) {
  stage.home();
  fake.set_miss_counts(1, counts(0.5), 1);
  const auto r = stage.move_to(20.0);
  EXPECT_EQ(r.attempts, 2);
  EXPECT_NEAR(r.position_deg, 20.0, 0.01);
  fake.set_miss_counts(1, counts(0.5), 10);
  try {
    (void)stage.move_to(30.0);
    FAIL();
  } catch (const ci::StageTimeoutError& e) {
    EXPECT_NE(std::string(e.what()).find("after 3 attempts"), std::string::npos) << e.what();
  }
}

TEST_P(StageLink, AbortStopsAMoveFromAnotherThread) {
  stage.home();
  fake.set_stall(1, true);
  std::thread aborter([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(100));
    stage.request_abort();
  });
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_THROW((void)stage.move_to(3600.0), ci::StageAbortedError);  // a 12 s timeout
  aborter.join();
  EXPECT_LT(since_s(t0), 2.0);  // woken by the abort, not by the move timeout
  stage.clear_abort();
  fake.set_stall(1, false);
  EXPECT_NEAR(stage.move_to(1.0).position_deg, 1.0, 0.01);
}

INSTANTIATE_TEST_SUITE_P(
    Links, StageLink,
    ::testing::Values(StageCase{FakeStage::Link::tcp, "generic", "TcpGeneric"},
                      StageCase{FakeStage::Link::rtu, "generic", "RtuGeneric"},
                      StageCase{FakeStage::Link::tcp, "oriental-az", "TcpOrientalAz"},
                      StageCase{FakeStage::Link::rtu, "oriental-az", "RtuOrientalAz"}),
    [](const auto& info) { return std::string(info.param.name); });

TEST(ModbusStage, ReconnectsAfterTheServerDropsTheLink) {
  FakeStage fake(FakeStage::Link::tcp, ci::generic_profile());
  ci::ModbusStage stage("sweep", ci::parse_modbus_uri(fake.uri(1)), ci::generic_profile(),
                        fast_options());
  stage.home();
  fake.drop_connection_after(1);
  const auto r = stage.move_to(15.0);
  EXPECT_NEAR(r.position_deg, 15.0, 0.01);
  EXPECT_GE(stage.link()->reconnects(), 1);
  EXPECT_GE(fake.accepted(), 2);
}

TEST(ModbusStage, LinkLossFailsAfterBoundedReconnects) {
  FakeStage fake(FakeStage::Link::tcp, ci::generic_profile());
  ci::StageOptions o = fast_options();
  o.link.max_reconnects = 2;
  ci::ModbusStage stage("sweep", ci::parse_modbus_uri(fake.uri(1)), ci::generic_profile(), o);
  stage.home();
  fake.stop_listening();
  const auto t0 = std::chrono::steady_clock::now();
  try {
    (void)stage.read_state();
    FAIL();
  } catch (const ci::LinkError& e) {
    EXPECT_NE(std::string(e.what()).find("2 reconnects failed"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("stage 'sweep'"), std::string::npos) << e.what();
  }
  EXPECT_LT(since_s(t0), 5.0);
}

TEST(ModbusStage, TwoStagesShareOneTcpLink) {
  FakeStage fake(FakeStage::Link::tcp, ci::generic_profile(), {1, 2});
  ci::ModbusLinkPool pool;
  const auto u1 = ci::parse_modbus_uri(fake.uri(1));
  const auto u2 = ci::parse_modbus_uri(fake.uri(2));
  const auto link = pool.get(u1);
  EXPECT_EQ(pool.get(u2), link);
  ci::ModbusStage sweep("sweep", u1, ci::generic_profile(), fast_options(), link);
  ci::ModbusStage index("index", u2, ci::generic_profile(), fast_options(), link);
  sweep.home();
  index.home();
  (void)sweep.move_to(30.0);
  (void)index.move_to(-60.0);
  EXPECT_EQ(fake.position_counts(1), 30000);
  EXPECT_EQ(fake.position_counts(2), -60000);
  EXPECT_EQ(fake.accepted(), 1);  // one connection for both units
}

// oriental-az has no homed bit (its absolute encoder keeps the position): generic only.
// The driver reads the homed bit before a move and refuses, writing nothing: a drive that
// restarted behind a link loss would otherwise latch alarm 3 (not homed).
TEST(ModbusStage, MoveWhileNotHomedIsRefusedBeforeAnythingIsWritten) {
  for (const auto link : {FakeStage::Link::tcp, FakeStage::Link::rtu}) {
    FakeStage fake(link, ci::generic_profile());
    ci::ModbusStage stage("sweep", ci::parse_modbus_uri(fake.uri(1)), ci::generic_profile(),
                          fast_options());
    EXPECT_EQ(stage.homed(), false);
    try {
      (void)stage.move_to(5.0);
      FAIL();
    } catch (const ci::StageNotHomedError& e) {
      EXPECT_NE(std::string(e.what()).find("not homed (bit 3 of status register 0x0009 reads 0"),
                std::string::npos)
          << e.what();
      EXPECT_EQ(e.command(), "read 0x0009 (status)");
    }
    EXPECT_EQ(fake.writes(), 0);
    EXPECT_EQ(fake.alarm_code(1), 0);
    stage.home();
    EXPECT_EQ(stage.homed(), true);
    EXPECT_NEAR(stage.move_to(5.0).position_deg, 5.0, 0.01);
  }
  FakeStage az(FakeStage::Link::tcp, ci::oriental_az_profile());
  ci::ModbusStage stage("index", ci::parse_modbus_uri(az.uri(1)), ci::oriental_az_profile(),
                        fast_options());
  EXPECT_EQ(stage.homed(), std::nullopt);
}

TEST(ModbusStage, SetMotionRefusesWhatTheRegistersCannotHoldAndWritesTheRest) {
  FakeStage fake(FakeStage::Link::tcp, ci::generic_profile());
  auto log = std::make_shared<ci::WireLog>();
  ci::ModbusStage stage("sweep", ci::parse_modbus_uri(fake.uri(1)), ci::generic_profile(),
                        fast_options(), nullptr, log);
  // 1e308 deg/s x 1000 counts/deg: llround would be undefined behaviour.
  for (const double bad : {1e308, 2.2e6, std::numeric_limits<double>::quiet_NaN(), 0.0, -5.0}) {
    try {
      stage.set_motion(bad, 100.0);
      ADD_FAILURE() << bad << " accepted";
    } catch (const std::invalid_argument& e) {
      EXPECT_NE(std::string(e.what()).find("speed_deg_per_s"), std::string::npos) << e.what();
    }
  }
  try {
    stage.set_motion(100.0, 1e308);
    FAIL();
  } catch (const std::invalid_argument& e) {
    EXPECT_NE(std::string(e.what()).find(
                  "acceleration_deg_per_s2 1e+308 does not fit the acceleration register "
                  "0x0006-0x0007 (i32: at most 2147483647 counts"),
              std::string::npos)
        << e.what();
  }
  EXPECT_EQ(stage.options().speed_deg_per_s, 360.0);  // unchanged by the refusals
  EXPECT_EQ(fake.writes(), 0);
  stage.set_motion(2000.0, 50.0);  // 2e6 counts/s fits an i32
  stage.write_motion();
  EXPECT_EQ(fake.writes(), 2);
  std::vector<std::string> lines;
  for (const auto& e : log->entries()) lines.push_back(ci::format(e));
  const auto has = [&](const std::string& part) {
    return std::any_of(lines.begin(), lines.end(),
                       [&](const std::string& l) { return l.find(part) != std::string::npos; });
  };
  EXPECT_TRUE(has("sweep > unit 1 FC16 write 0x0004-0x0005 (speed): 0x001E 0x8480"));  // 2e6
  EXPECT_TRUE(has("sweep > unit 1 FC16 write 0x0006-0x0007 (acceleration): 0x0000 0xC350"));
}

TEST(ModbusStage, ExceptionsFiveAndSixAreTransientTheOthersAreNot) {
  for (int code = 1; code <= 11; ++code) {
    const ci::ModbusExceptionError e("x", 0, code);
    EXPECT_EQ(e.transient(), code == 5 || code == 6 || code == 11) << code;
  }
  FakeStage fake(FakeStage::Link::tcp, ci::generic_profile());
  auto log = std::make_shared<ci::WireLog>();
  ci::ModbusStage stage("sweep", ci::parse_modbus_uri(fake.uri(1)), ci::generic_profile(),
                        fast_options(), nullptr, log);
  stage.home();
  fake.set_exception_on_next_write(6);
  try {
    (void)stage.move_to(10.0);
    FAIL();
  } catch (const ci::ModbusExceptionError& e) {
    EXPECT_EQ(e.code(), 6);
    EXPECT_TRUE(e.transient());
    EXPECT_EQ(e.command(), "write 0x0000-0x0001 (target)");
  }
  EXPECT_NEAR(stage.move_to(10.0).position_deg, 10.0, 0.01);
  bool logged = false;
  for (const auto& e : log->entries())
    logged = logged || ci::format(e).find("sweep < unit 1 FC16 exception 6 (server device busy)") !=
                           std::string::npos;
  EXPECT_TRUE(logged);
}

TEST(ModbusStage, RepeatedTimeoutsReconnectThenRecover) {
  FakeStage fake(FakeStage::Link::tcp, ci::generic_profile());
  ci::StageOptions o = fast_options();
  o.link.timeout_retries = 1;
  ci::ModbusStage stage("sweep", ci::parse_modbus_uri(fake.uri(1)), ci::generic_profile(), o);
  stage.home();
  fake.set_silent_requests(2);  // the first try and its resend go unanswered
  const auto t0 = std::chrono::steady_clock::now();
  EXPECT_NEAR(stage.position_deg(), 0.0, 1e-9);
  EXPECT_GE(since_s(t0), 0.6);  // two response timeouts of 0.3 s
  EXPECT_EQ(stage.link()->reconnects(), 1);
  EXPECT_EQ(fake.accepted(), 2);
}

TEST(ModbusStage, AStageThatStopsAnsweringFailsInBoundedTime) {
  FakeStage fake(FakeStage::Link::tcp, ci::generic_profile());
  ci::StageOptions o = fast_options();
  o.link.timeout_retries = 1;
  o.link.max_reconnects = 1;
  ci::ModbusStage stage("sweep", ci::parse_modbus_uri(fake.uri(1)), ci::generic_profile(), o);
  stage.home();
  fake.set_silent_requests(1000);
  const auto t0 = std::chrono::steady_clock::now();
  try {
    (void)stage.read_state();
    FAIL();
  } catch (const ci::LinkError& e) {
    EXPECT_NE(std::string(e.what()).find("requests unanswered"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find("read 0x0002-0x000A (position, status, alarm)"),
              std::string::npos)
        << e.what();
    EXPECT_EQ(e.command(), "read 0x0002-0x000A (position, status, alarm)");
  }
  // (1 + 1 resend) x 0.3 s, twice (first connection and one reconnect), plus the delay.
  EXPECT_GE(since_s(t0), 1.2);
  EXPECT_LT(since_s(t0), 5.0);
}

TEST(ModbusStage, WireLogRecordsEveryRequestAndResponseAndErrors) {
  FakeStage fake(FakeStage::Link::tcp, ci::generic_profile());
  auto log = std::make_shared<ci::WireLog>();
  ci::ModbusStage stage("sweep", ci::parse_modbus_uri(fake.uri(1)), ci::generic_profile(),
                        fast_options(), nullptr, log);
  stage.home();
  (void)stage.move_to(-1.0);
  fake.raise_alarm(1, 2);
  EXPECT_THROW((void)stage.move_to(2.0), ci::StageAlarmError);
  std::vector<std::string> lines;
  for (const auto& e : log->entries()) lines.push_back(ci::format(e));
  const auto has = [&](const std::string& part) {
    return std::any_of(lines.begin(), lines.end(),
                       [&](const std::string& l) { return l.find(part) != std::string::npos; });
  };
  EXPECT_TRUE(has("sweep ! home"));
  EXPECT_TRUE(has("sweep > unit 1 FC16 write 0x0008 (command): 0x0002"));
  EXPECT_TRUE(has("sweep < unit 1 FC16 ok"));
  // The move: the target (-1000 counts), then speed and acceleration in one write.
  EXPECT_TRUE(has("sweep > unit 1 FC16 write 0x0000-0x0001 (target): 0xFFFF 0xFC18"));
  // Status polls, request and response with the values.
  EXPECT_TRUE(has("sweep > unit 1 FC03 read 0x0002-0x000A (position, status, alarm)"));
  EXPECT_TRUE(has("sweep < unit 1 FC03 0x0002-0x000A: 0xFFFF 0xFC18 0x"));
  EXPECT_TRUE(has("= position -1.0000 deg, status 0x"));
  EXPECT_TRUE(has(", alarm 2"));
  EXPECT_TRUE(has("sweep ! at -1.0000 deg after 1 attempt(s)"));
  EXPECT_TRUE(has("sweep ! stage 'sweep' (unit 1 at"));
  EXPECT_TRUE(has("alarm 2 (stall / following error) in register 0x000A (alarm)"));
  // Every line carries a UTC time stamp with microseconds.
  for (const auto& l : lines) {
    ASSERT_GE(l.size(), 28u) << l;
    EXPECT_EQ(l[4], '-') << l;
    EXPECT_EQ(l[26], 'Z') << l;
  }
}

// issue 10: a move writes the speed and acceleration only when the status read before it (the
// generic map's 0x0002-0x000A spans 0x0004-0x0007) shows the drive not holding them: the first
// move, and any move after the drive lost them (a restart, another client); otherwise the
// target and the command alone (4 requests a move instead of 5 before).
TEST(ModbusStage, AMoveWritesTheSpeedOnlyWhenTheDriveDoesNotHoldIt) {
  FakeStage fake(FakeStage::Link::tcp, ci::generic_profile());
  auto log = std::make_shared<ci::WireLog>();
  ci::ModbusStage stage("sweep", ci::parse_modbus_uri(fake.uri(1)), ci::generic_profile(),
                        fast_options(), nullptr, log);
  stage.home();
  // The requests of one move, the status polls after the command left out.
  const auto move_requests = [&](double deg) {
    (void)log->take();
    EXPECT_NEAR(stage.move_to(deg).position_deg, deg, 0.01);
    std::vector<std::string> sent;
    for (const auto& e : log->take())
      if (e.direction == ci::WireDirection::sent) sent.push_back(e.text);
    const auto command = std::find(sent.begin(), sent.end(),
                                   "unit 1 FC16 write 0x0008 (command): 0x0001");
    EXPECT_NE(command, sent.end());
    return std::vector<std::string>(sent.begin(), command == sent.end() ? command : command + 1);
  };
  const std::string status = "unit 1 FC03 read 0x0002-0x000A (position, status, alarm)";
  const std::string command = "unit 1 FC16 write 0x0008 (command): 0x0001";
  // 360 deg/s and 3600 deg/s^2 at 1000 counts/deg: 360000 = 0x00057E40, 3600000 = 0x0036EE80.
  const std::string motion = "unit 1 FC16 write 0x0004-0x0007 (speed): 0x0005 0x7E40 0x0036 0xEE80";
  EXPECT_EQ(move_requests(10.0),
            (std::vector<std::string>{
                status, "unit 1 FC16 write 0x0000-0x0001 (target): 0x0000 0x2710", motion, command}));
  EXPECT_EQ(move_requests(20.0),
            (std::vector<std::string>{
                status, "unit 1 FC16 write 0x0000-0x0001 (target): 0x0000 0x4E20", command}));
  // A drive that lost its motion settings (here another client wrote its own): written again.
  ci::ModbusStage other("other", ci::parse_modbus_uri(fake.uri(1)), ci::generic_profile(),
                        fast_options());
  other.set_motion(90.0, 900.0);
  other.write_motion();
  EXPECT_EQ(move_requests(30.0),
            (std::vector<std::string>{
                status, "unit 1 FC16 write 0x0000-0x0001 (target): 0x0000 0x7530", motion, command}));
  EXPECT_EQ(move_requests(25.0).size(), 3u);
  // New motion settings (the sequence's): written with the next move, once.
  stage.set_motion(180.0, 1800.0);
  EXPECT_EQ(move_requests(15.0),
            (std::vector<std::string>{
                status, "unit 1 FC16 write 0x0000-0x0001 (target): 0x0000 0x3A98",
                "unit 1 FC16 write 0x0004-0x0007 (speed): 0x0002 0xBF20 0x001B 0x7740", command}));
  EXPECT_EQ(move_requests(5.0).size(), 3u);
}

// issue 10: a move prepared while the stage settles (its checks and its target written, no
// command) is started by the command alone; another target, or anything else in between,
// starts afresh. A drive that restarted in between reads not homed right after the command:
// stopped, StageNotHomedError (retryable: the engine homes it), never a move from a lost zero.
TEST(ModbusStage, APreparedMoveIsStartedByItsCommandAlone) {
  FakeStage fake(FakeStage::Link::tcp, ci::generic_profile());
  auto log = std::make_shared<ci::WireLog>();
  ci::ModbusStage stage("sweep", ci::parse_modbus_uri(fake.uri(1)), ci::generic_profile(),
                        fast_options(), nullptr, log);
  stage.home();
  (void)stage.move_to(10.0);
  const auto sent = [&] {
    std::vector<std::string> out;
    for (const auto& e : log->take())
      if (e.direction == ci::WireDirection::sent) out.push_back(e.text);
    return out;
  };
  const std::string status = "unit 1 FC03 read 0x0002-0x000A (position, status, alarm)";
  const std::string command = "unit 1 FC16 write 0x0008 (command): 0x0001";
  (void)sent();
  // Right after the arrival the poll that found the stage in position is the state checked:
  // the target alone is written.
  stage.prepare_move(20.0);
  EXPECT_EQ(sent(),
            (std::vector<std::string>{"unit 1 FC16 write 0x0000-0x0001 (target): 0x0000 0x4E20"}));
  EXPECT_EQ(fake.position_counts(1), 10000) << "a prepared move does not move";
  EXPECT_TRUE(stage.move_prepared(20.0));
  EXPECT_NEAR(stage.move_to(20.0).position_deg, 20.0, 0.01);
  auto move = sent();
  ASSERT_GE(move.size(), 2u);
  EXPECT_EQ(move[0], command) << "the command is the move's first request";
  for (std::size_t k = 1; k < move.size(); ++k) EXPECT_EQ(move[k], status);
  // Prepared for another target (or the settings changed): the move starts afresh.
  stage.prepare_move(30.0);
  EXPECT_FALSE(stage.move_prepared(35.0));
  (void)sent();
  EXPECT_NEAR(stage.move_to(35.0).position_deg, 35.0, 0.01);
  move = sent();
  ASSERT_GE(move.size(), 3u);
  EXPECT_EQ(move[0], status);
  EXPECT_EQ(move[1], "unit 1 FC16 write 0x0000-0x0001 (target): 0x0000 0x88B8");
  EXPECT_EQ(move[2], command);
  stage.prepare_move(40.0);
  stage.stop();
  EXPECT_FALSE(stage.move_prepared(40.0)) << "any other operation forgets it";
  // Not right after an arrival (the stop was sent since): the status is read first.
  (void)sent();
  stage.prepare_move(40.0);
  EXPECT_EQ(sent(), (std::vector<std::string>{
                        status, "unit 1 FC16 write 0x0000-0x0001 (target): 0x0000 0x9C40"}));
  // The drive restarts between the preparation and the command.
  stage.prepare_move(50.0);
  fake.set_homed(1, false);
  try {
    (void)stage.move_to(50.0);
    FAIL() << "a move on a drive that lost its home went through";
  } catch (const ci::StageNotHomedError& e) {
    EXPECT_NE(std::string(e.what()).find("not homed (bit 3 of status register 0x0009 reads 0"),
              std::string::npos)
        << e.what();
    EXPECT_NE(std::string(e.what()).find("the drive restarted; stopped"), std::string::npos)
        << e.what();
  }
  EXPECT_EQ(sent().back(), "unit 1 FC16 write 0x0008 (command): 0x0003") << "stopped";
  EXPECT_NE(fake.position_counts(1), 50000);
}

// oriental-az's direct-data block holds the speed: it stays one write of the whole block (with
// the trigger that starts the move), every move.
TEST(ModbusStage, OrientalAzWritesItsWholeBlockEveryMove) {
  FakeStage fake(FakeStage::Link::tcp, ci::oriental_az_profile());
  auto log = std::make_shared<ci::WireLog>();
  ci::ModbusStage stage("index", ci::parse_modbus_uri(fake.uri(1)), ci::oriental_az_profile(),
                        fast_options(), nullptr, log);
  stage.home();
  for (const double deg : {10.0, 20.0}) {
    (void)log->take();
    (void)stage.move_to(deg);
    int block = 0, writes = 0;
    for (const auto& e : log->take()) {
      if (e.direction != ci::WireDirection::sent || e.text.find("FC16") == std::string::npos)
        continue;
      ++writes;
      block += e.text.rfind("unit 1 FC16 write 0x0058-0x0067 (data_number):", 0) == 0;
    }
    EXPECT_EQ(block, 1) << deg;
    EXPECT_EQ(writes, 1) << deg;
  }
}

// issue 9 §2: after a link loss, the refused reconnects must not hide what went wrong first.
TEST(ModbusStage, ALostLinkKeepsItsFirstErrorBesideTheRefusedReconnects) {
  FakeStage fake(FakeStage::Link::tcp, ci::generic_profile());
  ci::StageOptions o = fast_options();
  o.link.max_reconnects = 2;
  o.link.reconnect_delay = std::chrono::milliseconds(10);
  ci::ModbusStage stage("sweep", ci::parse_modbus_uri(fake.uri(1)), ci::generic_profile(), o);
  stage.home();
  fake.stop_listening();
  try {
    (void)stage.read_state();
    FAIL();
  } catch (const ci::LinkError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("link lost (first "), std::string::npos) << what;
    EXPECT_NE(what.find("; then cannot connect: Connection refused"), std::string::npos) << what;
    EXPECT_NE(what.find("2 reconnects failed"), std::string::npos) << what;
    EXPECT_EQ(e.command(), "read 0x0002-0x000A (position, status, alarm)");
  }
}

// The re-homing after a drive restart: a latched alarm 3 (not homed) is what homing cures, so
// home() resets it first; any other alarm still stops it.
TEST(ModbusStage, HomeResetsANotHomedAlarmButNoOther) {
  FakeStage fake(FakeStage::Link::tcp, ci::generic_profile());
  ci::ModbusStage stage("sweep", ci::parse_modbus_uri(fake.uri(1)), ci::generic_profile(),
                        fast_options());
  fake.raise_alarm(1, 3);
  stage.home();
  EXPECT_EQ(fake.alarm_code(1), 0);
  EXPECT_EQ(stage.homed(), true);
  EXPECT_NEAR(stage.move_to(15.0).position_deg, 15.0, 0.01);
  fake.raise_alarm(1, 2);
  EXPECT_THROW(stage.home(), ci::StageAlarmError);
  EXPECT_EQ(fake.alarm_code(1), 2);
}
