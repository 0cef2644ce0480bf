// The daemon's hardware bench (BenchIo over the instruments/ drivers) against the real
// calbench-sim on loopback: every Modbus request in the wire log, the sequence's motion
// overrides, transient faults as retryable BenchFaults naming instrument and command, lost
// triggers detected by the protocol, a simulator restarted mid-run, probe().
#include <gtest/gtest.h>
#include <poll.h>
#include <sys/inotify.h>
#include <unistd.h>

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>

#include "../child_process.hpp"
#include "calbench/instruments/bench_config.hpp"
#include "calbench/instruments/errors.hpp"
#include "calbench/instruments/meter_34401a.hpp"
#include "calbench/instruments/scpi_session.hpp"
#include "calbench/instruments/wire_log.hpp"
#include "calbench/sequences/sequence.hpp"
#include "engine/bench_io.hpp"
#include "test_time.hpp"

namespace ci = calbench::instruments;
namespace fs = std::filesystem;
using calbench::daemon::BenchFault;
using calbench::daemon::BenchIo;
using calbench::test::ChildProcess;
using nlohmann::json;

namespace {

bool wait_for_file(const fs::path& dir, const std::string& name,
                   std::chrono::milliseconds timeout) {
  const int fd = inotify_init1(IN_CLOEXEC);
  if (fd < 0) return false;
  inotify_add_watch(fd, dir.c_str(), IN_MOVED_TO | IN_CLOSE_WRITE | IN_CREATE);
  const auto deadline = std::chrono::steady_clock::now() + calbench::test_support::within(timeout);
  bool found = fs::exists(dir / name);
  while (!found) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) break;
    pollfd p{fd, POLLIN, 0};
    if (::poll(&p, 1, static_cast<int>(left.count())) > 0) {
      char buf[4096];
      (void)::read(fd, buf, sizeof buf);
    }
    found = fs::exists(dir / name);
  }
  ::close(fd);
  return found;
}

bool contains(const std::string& text, const std::string& part) {
  return text.find(part) != std::string::npos;
}

class HardwareBenchVsSim : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() / ("calbench-hwbench-" + std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    std::ifstream in(std::string(CALBENCH_SOURCE_DIR) + "/config/sim-bench.json");
    ASSERT_TRUE(in) << "config/sim-bench.json missing";
    json config = json::parse(in);
    config["time_scale"] = time_scale_;
    for (auto& m : config["meters"]) m["timeout_s"] = 1;
    customize(config);
    std::ofstream(dir_ / "bench.json") << config.dump(2);
    start_sim(dir_ / "bench.json");
    bench_ = ci::load_bench_config(dir_ / "ready.json");
    customize_bench(bench_);
    io_ = calbench::daemon::make_hardware_bench(bench_, log_);
  }

  virtual void customize(json&) {}
  // Values a bench config may no longer hold (its schema), given to the drivers directly.
  virtual void customize_bench(ci::BenchConfig&) {}

  void TearDown() override {
    io_.reset();
    stop_sim();
    std::error_code ec;
    fs::remove_all(dir_, ec);
  }

  // The ready file names the bound ports: starting from it again listens on the same ones.
  void start_sim(const fs::path& config) {
    fs::remove(dir_ / "ready.json");
    sim_.emplace(std::vector<std::string>{
        CALBENCH_SIM_PATH, "--config", config.string(), "--time-scale", std::to_string(time_scale_),
        "--ready-file", (dir_ / "ready.json").string(), "--log-level", "warn"});
    ASSERT_TRUE(wait_for_file(dir_, "ready.json", std::chrono::seconds(20)))
        << "calbench-sim did not write its ready file";
  }
  void stop_sim() {
    if (!sim_) return;
    const int status = sim_->stop();
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << "status " << status;
    sim_.reset();
  }
  void restart_sim_on_the_same_ports() {
    fs::copy_file(dir_ / "ready.json", dir_ / "bound.json", fs::copy_options::overwrite_existing);
    stop_sim();
    start_sim(dir_ / "bound.json");
  }

  // One request to the simulator's control endpoint (a JSON line each way).
  json control(const json& request) {
    const json ready = json::parse(std::ifstream(dir_ / "ready.json"));
    ci::ScpiSession s("control",
                      ci::parse_scpi_uri(ready["simulation"]["control"].get<std::string>()));
    s.open();
    const json reply = json::parse(s.query(request.dump(), std::chrono::seconds(5)));
    s.close();
    return reply;
  }
  void add_fault(const json& fault) {
    const json r = control({{"op", "add_fault"}, {"fault", fault}});
    ASSERT_TRUE(r.value("ok", false)) << r.dump();
  }

  // How many requests the simulator has counted for an instrument (its fault conditions count
  // from the simulator's start).
  std::uint64_t requests_to(const std::string& instrument) {
    const json st = control({{"op", "state"}});
    for (const char* kind : {"meters", "stages"})
      if (st.contains(kind) && st[kind].contains(instrument))
        return st[kind][instrument]["requests"].get<std::uint64_t>();
    ADD_FAILURE() << "the simulator's state has no request count: " << st.dump();
    return 0;
  }

  std::vector<std::string> log_lines() const {
    std::vector<std::string> lines;
    for (const auto& e : log_->entries()) lines.push_back(ci::format(e));
    return lines;
  }
  bool logged(const std::string& pattern) const {
    const std::regex re(pattern);
    const auto lines = log_lines();
    return std::any_of(lines.begin(), lines.end(),
                       [&](const std::string& l) { return std::regex_search(l, re); });
  }

  static calbench::sequences::MeterSettings settings() {
    calbench::sequences::MeterSettings s;
    s.range_v = 10;
    s.nplc = 1;
    s.autozero = calbench::sequences::Autozero::off;
    return s;
  }

  double time_scale_ = 0.01;
  fs::path dir_;
  std::optional<ChildProcess> sim_;
  ci::BenchConfig bench_;
  std::shared_ptr<ci::WireLog> log_ = std::make_shared<ci::WireLog>();
  std::unique_ptr<BenchIo> io_;
};

}  // namespace

// Every stage exchange is in the wire log, as every meter exchange is.
TEST_F(HardwareBenchVsSim, EveryModbusRequestAndResponseOfAMoveIsInTheWireLog) {
  io_->open();
  io_->home("sweep");
  EXPECT_NEAR(io_->move("sweep", 30.0), 30.0, 0.05);
  for (const auto& s : io_->status()) {
    EXPECT_TRUE(s.connected) << s.name;
    if (s.kind == "stage") {
      EXPECT_TRUE(contains(s.identity, "stage '" + s.name + "' (unit ")) << s.identity;
    }
  }
  // generic profile: target 0x0000 (i32), command 0x0008, position/status/alarm 0x0002-0x000A.
  // 30 deg = 30000 counts = 0x00007530.
  const std::string t = R"(^\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{6}Z sweep )";
  EXPECT_TRUE(logged(t + R"(> unit 1 FC16 write 0x0000-0x0001 \(target\): 0x0000 0x7530)"));
  EXPECT_TRUE(logged(t + R"(< unit 1 FC16 ok)"));
  EXPECT_TRUE(logged(t + R"(> unit 1 FC16 write 0x0008 \(command\): 0x0001)"));  // move
  EXPECT_TRUE(logged(t + R"(> unit 1 FC03 read 0x0002-0x000A \(position, status, alarm\))"));
  EXPECT_TRUE(logged(
      t +
      R"(< unit 1 FC03 0x0002-0x000A: 0x0000 0x7530 .* = position 30\.0000 deg, status 0x[0-9A-F]{4}, alarm 0)"));
  EXPECT_TRUE(logged(t + R"(! move to 30\.0000 deg)"));
  // The index stage shares the TCP link; its requests carry its unit.
  EXPECT_TRUE(logged(R"(Z index > unit 2 FC03 read 0x0002-0x000A)"));
}

// The sequence's speed and acceleration are what the drive moves with.
class HardwareBenchSlowClock : public HardwareBenchVsSim {
 protected:
  void SetUp() override {
    time_scale_ = 0.1;
    HardwareBenchVsSim::SetUp();
  }
};

TEST_F(HardwareBenchSlowClock, MotionOverridesChangeTheMoveTime) {
  io_->open();
  io_->home("sweep");
  const auto timed_move = [&](double deg) {
    const auto t0 = std::chrono::steady_clock::now();
    EXPECT_NEAR(io_->move("sweep", deg), deg, 0.05);
    return std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  };
  // 150 deg at 10 deg/s: 15 s + 0.01 s ramp, at 100 deg/s: 1.5 s + 0.1 s (x 0.1 time scale).
  io_->set_motion("sweep", 10.0, 1000.0);
  EXPECT_TRUE(logged(R"(sweep > unit 1 FC16 write 0x0004-0x0005 \(speed\): 0x0000 0x2710)"));
  const double slow_s = timed_move(150.0);
  io_->set_motion("sweep", 100.0, std::nullopt);  // acceleration: the bench's 60 deg/s^2
  EXPECT_TRUE(logged(R"(sweep > unit 1 FC16 write 0x0004-0x0005 \(speed\): 0x0001 0x86A0)"));
  EXPECT_TRUE(logged(R"(sweep > unit 1 FC16 write 0x0006-0x0007 \(acceleration\): 0x0000 0xEA60)"));
  const double fast_s = timed_move(0.0);
  // Expected 1.501 s against 0.15 + 100/60 * 0.1 = 0.317 s: a ratio of 4.7.
  std::printf("150 deg at 10 deg/s: %.3f s, at 100 deg/s: %.3f s, ratio %.2f\n", slow_s, fast_s,
              slow_s / fast_s);
  EXPECT_NEAR(slow_s, 1.501, 0.25);
  EXPECT_NEAR(fast_s, 0.317, 0.15);
  EXPECT_GT(slow_s / fast_s, 3.5) << slow_s << " s against " << fast_s << " s";
  EXPECT_LT(slow_s / fast_s, 6.5) << slow_s << " s against " << fast_s << " s";
}

// The drive sets its in-position bit a window after the profile's end (the simulated stage's
// in_position_settle_s): the window is part of the expected time, and one read at its end finds
// the stage in position rather than reads all through it.
class HardwareBenchInPositionWindow : public HardwareBenchVsSim {
 protected:
  void SetUp() override {
    time_scale_ = 0.1;
    HardwareBenchVsSim::SetUp();
  }
  void customize(json& config) override {
    config["simulation"]["stages"]["sweep"]["in_position_settle_s"] = 0.3;  // 30 ms real
  }
};

TEST_F(HardwareBenchInPositionWindow, OneStatusReadAtTheEndOfTheWindowFindsTheStageInPosition) {
  io_->open();
  io_->home("sweep");
  log_->take();
  // 20 deg at 30 deg/s and 60 deg/s^2: 1.167 s, and 0.3 s of window, at time scale 0.1.
  EXPECT_NEAR(io_->move("sweep", 20.0), 20.0, 0.05);
  int reads_after_command = 0;
  bool commanded = false;
  for (const std::string& line : log_lines()) {
    if (contains(line, "sweep > unit 1 FC16 write 0x0008 (command)")) commanded = true;
    if (commanded && contains(line, "sweep > unit 1 FC03 read")) ++reads_after_command;
  }
  EXPECT_TRUE(commanded);
  // One at once after the command, one at the expected end (window included); one more for
  // slack. Reading all through the window would take many more.
  EXPECT_GE(reads_after_command, 2);
  EXPECT_LE(reads_after_command, 3) << "status reads from the command to in position";
}

TEST_F(HardwareBenchVsSim, ASpeedTheRegisterCannotHoldIsRefusedNamingTheRegister) {
  io_->open();
  for (const double speed : {1e308, 3e6, std::numeric_limits<double>::infinity(), -1.0}) {
    try {
      io_->set_motion("sweep", speed, std::nullopt);
      ADD_FAILURE() << speed << " accepted";
    } catch (const BenchFault& f) {
      EXPECT_FALSE(f.retryable());
      EXPECT_EQ(f.instrument(), "sweep");
      EXPECT_TRUE(contains(f.command(), "0x0004 (speed)")) << f.command();
      EXPECT_TRUE(contains(f.what(), "speed_deg_per_s")) << f.what();
      if (speed == 3e6) {
        EXPECT_TRUE(contains(f.what(), "does not fit the speed register")) << f.what();
      }
    }
  }
  // Nothing was written, and the stage still moves at its configured speed.
  EXPECT_FALSE(logged("write 0x0004-0x0005 \\(speed\\)"));
  io_->home("sweep");
  EXPECT_NEAR(io_->move("sweep", 5.0), 5.0, 0.05);
}

// Exceptions 5 and 6 are transient by the Modbus specification.
TEST_F(HardwareBenchVsSim, ModbusExceptionsFiveAndSixAreRetryableFourIsNot) {
  io_->open();
  io_->home("sweep");
  for (const int code : {6, 5, 4}) {
    add_fault({{"target", "sweep"}, {"kind", "exception"}, {"code", code}, {"count", 1}});
    try {
      (void)io_->move("sweep", 10.0 + code);
      ADD_FAILURE() << "exception " << code << " not reported";
    } catch (const BenchFault& f) {
      EXPECT_EQ(f.retryable(), code != 4) << code;
      EXPECT_EQ(f.instrument(), "sweep");
      EXPECT_TRUE(contains(f.command(), "read 0x0002-0x000A")) << f.command();
      EXPECT_TRUE(contains(f.what(), "Modbus exception " + std::to_string(code))) << f.what();
    }
    EXPECT_TRUE(logged("sweep < unit 1 FC03 exception " + std::to_string(code) + " \\("));
    EXPECT_NEAR(io_->move("sweep", 10.0 + code), 10.0 + code, 0.05);  // once: the next works
  }
  EXPECT_TRUE(logged(R"(exception 6 \(server device busy\))"));
}

// A lost trigger is detected by the protocol, not by comparing values.
TEST_F(HardwareBenchVsSim, ALostReadTriggerIsARetryableFaultNeverAnOldReading) {
  io_->open();
  io_->home("sweep");
  io_->configure_meters(settings(), 4);
  const auto first = io_->measure({calbench::calibration::Axis::x, calbench::calibration::Axis::z});
  ASSERT_EQ(first.size(), 2u);
  EXPECT_EQ(first[0].samples_v.size(), 4u);
  (void)io_->move("sweep", 90.0);  // u_z goes from +1 g to 0 g: 1.66 V lower
  // The next request to dmm-z, its READ?, is lost on the line.
  add_fault({{"target", "dmm-z"}, {"kind", "silence"}, {"count", 1}});
  try {
    (void)io_->measure({calbench::calibration::Axis::x, calbench::calibration::Axis::z});
    FAIL() << "a lost READ? went unnoticed";
  } catch (const BenchFault& f) {
    EXPECT_TRUE(f.retryable());
    EXPECT_EQ(f.instrument(), "dmm-z");
    EXPECT_EQ(f.command(), "READ?");
    EXPECT_TRUE(contains(f.what(), "no reply to 'READ?' within")) << f.what();
  }
  io_->recover("dmm-z");
  const auto again = io_->measure({calbench::calibration::Axis::x, calbench::calibration::Axis::z});
  ASSERT_EQ(again[1].samples_v.size(), 4u);
  double mean_before = 0, mean_after = 0;
  for (double v : first[1].samples_v) mean_before += v / 4;
  for (double v : again[1].samples_v) mean_after += v / 4;
  EXPECT_NEAR(std::fabs(mean_before - mean_after), 1.66, 0.03);  // the new position's reading
  EXPECT_TRUE(logged("dmm-z > READ\\?"));
  EXPECT_FALSE(logged("dmm-z > INIT"));
}

// What the caller does once the meters integrate may fail (a sink's error): the READ?s already
// sent are aborted, and the next measurement reads its own replies, never the abandoned ones.
TEST_F(HardwareBenchVsSim, AFailureOnceTheMetersStartedLeavesNoReplyDue) {
  io_->open();
  io_->home("sweep");
  io_->configure_meters(settings(), 4);
  const std::vector<calbench::calibration::Axis> xz = {calbench::calibration::Axis::x,
                                                       calbench::calibration::Axis::z};
  const auto first = io_->measure(xz);
  ASSERT_EQ(first.size(), 2u);
  EXPECT_THROW(io_->measure(xz, {}, [] { throw std::runtime_error("a sink failed"); }),
               std::runtime_error);
  (void)io_->move("sweep", 90.0);  // u_z goes from +1 g to 0 g: 1.66 V lower
  const auto again = io_->measure(xz, {}, [] {});
  ASSERT_EQ(again.size(), 2u);
  ASSERT_EQ(again[1].samples_v.size(), 4u);
  double mean_before = 0, mean_after = 0;
  for (double v : first[1].samples_v) mean_before += v / 4;
  for (double v : again[1].samples_v) mean_after += v / 4;
  EXPECT_NEAR(std::fabs(mean_before - mean_after), 1.66, 0.03);  // the new position's reading
}

// A drive restarted behind a link loss has lost its home, and the bench says so.
TEST_F(HardwareBenchVsSim, ARestartedSimulatorIsReconnectedAndTheLostHomeIsSeen) {
  io_->open();
  io_->home("sweep");
  EXPECT_TRUE(io_->homed("sweep"));
  EXPECT_NEAR(io_->move("sweep", 20.0), 20.0, 0.05);
  restart_sim_on_the_same_ports();
  // The stage's old connection is gone and the drive is not homed: retryable either way.
  try {
    (void)io_->move("sweep", 40.0);
    FAIL() << "a move on a drive that lost its home went through";
  } catch (const BenchFault& f) {
    EXPECT_TRUE(f.retryable()) << f.what();
    EXPECT_EQ(f.instrument(), "sweep");
    EXPECT_FALSE(f.command().empty());
    EXPECT_TRUE(contains(f.what(), "not homed")) << f.what();
  }
  io_->recover("sweep");
  EXPECT_FALSE(io_->homed("sweep"));
  io_->home("sweep");
  EXPECT_TRUE(io_->homed("sweep"));
  EXPECT_NEAR(io_->move("sweep", 40.0), 40.0, 0.05);
  // The meters' links were lost too: recover() reopens them.
  EXPECT_THROW(io_->configure_meters(settings(), 2), BenchFault);
  io_->recover("dmm-x");
  io_->recover("dmm-y");
  io_->recover("dmm-z");
  io_->configure_meters(settings(), 2);
  EXPECT_EQ(io_->measure({calbench::calibration::Axis::y}).at(0).samples_v.size(), 2u);
}

// The next move preloaded while the stage settles leaves one request, the command,
// between the reading and the motion; against the simulator restarted in between (not homed,
// its registers at their defaults) the move is a retryable fault, never a move from a lost zero.
TEST_F(HardwareBenchVsSim, APreparedMoveIsOneCommandAndARestartInBetweenIsRetryable) {
  io_->open();
  io_->home("sweep");
  EXPECT_NEAR(io_->move("sweep", 20.0), 20.0, 0.05);
  io_->preload_moves({{"sweep", 30.0}});
  (void)log_->take();
  EXPECT_NEAR(io_->move_together({{"sweep", 30.0}}).at(0), 30.0, 0.05);
  std::vector<std::string> sent;
  for (const auto& e : log_->take())
    if (e.instrument == "sweep" && e.direction == ci::WireDirection::sent) sent.push_back(e.text);
  ASSERT_GE(sent.size(), 2u);
  EXPECT_EQ(sent[0], "unit 1 FC16 write 0x0008 (command): 0x0001");
  for (std::size_t k = 1; k < sent.size(); ++k)
    EXPECT_EQ(sent[k], "unit 1 FC03 read 0x0002-0x000A (position, status, alarm)");

  io_->preload_moves({{"sweep", 40.0}});
  restart_sim_on_the_same_ports();
  try {
    (void)io_->move_together({{"sweep", 40.0}});
    FAIL() << "a move on a drive that lost its home went through";
  } catch (const BenchFault& f) {
    EXPECT_TRUE(f.retryable()) << f.what();
    EXPECT_EQ(f.instrument(), "sweep");
  }
  io_->recover("sweep");
  EXPECT_FALSE(io_->homed("sweep"));
  io_->home("sweep");
  EXPECT_NEAR(io_->move_together({{"sweep", 40.0}}).at(0), 40.0, 0.05);
}

// At a position the next move is preloaded while the meters integrate: every READ?
// is sent before the drive's target is written, and every reply is read after it, so that the
// preparation's request costs the position no round trip of its own; the move after it is
// then the command alone. The caller's `once_started` (the engine's "measuring" and what waited
// for a busy bench) comes after every READ? and before the preparation.
TEST_F(HardwareBenchVsSim, TheNextMoveIsPreparedWhileTheMetersIntegrate) {
  io_->open();
  io_->home("sweep");
  io_->configure_meters(settings(), 2);
  EXPECT_NEAR(io_->move("sweep", 20.0), 20.0, 0.05);
  (void)log_->take();
  std::vector<std::string> order;  // "dmm-x >", "sweep > unit 1 FC16 write 0x0000...", ...
  const auto take_log = [&] {
    for (const auto& e : log_->take())
      if (e.direction != ci::WireDirection::event)
        order.push_back(e.instrument + " " + char(e.direction) +
                        (e.instrument == "sweep" ? " " + e.text : ""));
  };
  int started_calls = 0;
  const auto readings =
      io_->measure({calbench::calibration::Axis::x, calbench::calibration::Axis::y,
                    calbench::calibration::Axis::z},
                   {{"sweep", 30.0}}, [&] {
                     ++started_calls;
                     take_log();
                     order.push_back("once started");
                   });
  EXPECT_EQ(started_calls, 1);
  ASSERT_EQ(readings.size(), 3u);
  for (const auto& r : readings) EXPECT_EQ(r.samples_v.size(), 2u) << r.meter;
  take_log();
  const auto at = [&](const std::string& line) {
    return std::find(order.begin(), order.end(), line) - order.begin();
  };
  const auto target = at("sweep > unit 1 FC16 write 0x0000-0x0001 (target): 0x0000 0x7530");
  const auto started = at("once started");
  ASSERT_LT(target, static_cast<long>(order.size())) << ::testing::PrintToString(order);
  EXPECT_LT(started, target) << ::testing::PrintToString(order);
  const auto size = static_cast<long>(order.size());
  for (const std::string meter : {"dmm-x", "dmm-y", "dmm-z"}) {
    // Both present first: a line missing would sit "after" everything.
    ASSERT_LT(at(meter + " >"), size) << meter << ": " << ::testing::PrintToString(order);
    ASSERT_LT(at(meter + " <"), size) << meter << ": " << ::testing::PrintToString(order);
    EXPECT_LT(at(meter + " >"), started) << meter << ": " << ::testing::PrintToString(order);
    EXPECT_GT(at(meter + " <"), target) << meter << ": " << ::testing::PrintToString(order);
  }
  EXPECT_NEAR(io_->move_together({{"sweep", 30.0}}).at(0), 30.0, 0.05);
  std::vector<std::string> sent;
  for (const auto& e : log_->take())
    if (e.instrument == "sweep" && e.direction == ci::WireDirection::sent) sent.push_back(e.text);
  ASSERT_FALSE(sent.empty());
  EXPECT_EQ(sent[0], "unit 1 FC16 write 0x0008 (command): 0x0001");
}

// After a persistent fault the message keeps the first error, not only "... not connected".
TEST_F(HardwareBenchVsSim, APersistentFaultKeepsTheFirstErrorAfterAFailedReconnect) {
  io_->open();
  io_->configure_meters(settings(), 2);
  add_fault({{"target", "dmm-y"}, {"kind", "silence"}, {"count", 0}});
  try {
    (void)io_->measure({calbench::calibration::Axis::y});
    FAIL();
  } catch (const BenchFault& f) {
    EXPECT_EQ(f.command(), "READ?");
    EXPECT_TRUE(f.retryable());
  }
  stop_sim();  // the meter is gone for good: the reconnect is refused
  try {
    io_->recover("dmm-y");
    FAIL() << "recover() of an unreachable meter succeeded";
  } catch (const BenchFault& f) {
    EXPECT_TRUE(f.retryable());
    EXPECT_EQ(f.instrument(), "dmm-y");
    EXPECT_EQ(f.command(), "connect");
    const std::string what = f.what();
    EXPECT_TRUE(contains(what, "meter 'dmm-y'")) << what;
    EXPECT_TRUE(contains(what, "refused")) << what;
    EXPECT_TRUE(contains(what, "first error: ")) << what;
    EXPECT_TRUE(contains(what, "no reply to 'READ?' within 1 s")) << what;
  }
  for (const auto& s : io_->status())
    if (s.name == "dmm-y") {
      EXPECT_FALSE(s.connected);
      EXPECT_TRUE(contains(s.last_error, "no reply to 'READ?'")) << s.last_error;
    }
  // A measurement now says what it tried, never only "not connected".
  try {
    (void)io_->measure({calbench::calibration::Axis::y});
    FAIL();
  } catch (const BenchFault& f) {
    EXPECT_FALSE(f.command().empty());
    EXPECT_TRUE(contains(f.what(), "first error: ")) << f.what();
  }
}

TEST_F(HardwareBenchVsSim, AStallNamesTheRegisterAndADurationPeopleRead) {
  io_->open();
  io_->home("sweep");
  add_fault({{"target", "sweep"}, {"kind", "stall"}, {"count", 1}});
  try {
    (void)io_->move("sweep", 30.0);
    FAIL();
  } catch (const BenchFault& f) {
    EXPECT_FALSE(f.retryable());
    EXPECT_EQ(f.command(), "move to 30.0000 deg");
    const std::string what = f.what();
    EXPECT_TRUE(std::regex_search(
        what,
        std::regex(
            R"(move to 30\.0000 deg \(target register 0x0000\): did not reach it within 2(\.\d\d?)? s \(attempt 1\); position .* status register 0x0009 reads 0x)")))
        << what;
  }
}

// probe() fills the status (GET /api/v1/bench) before any run.
TEST_F(HardwareBenchVsSim, ProbeFillsTheStatusAndNeverThrows) {
  io_->probe();
  const auto status = io_->status();
  ASSERT_EQ(status.size(), 5u);
  for (const auto& s : status) {
    EXPECT_TRUE(s.connected) << s.name << ": " << s.last_error;
    if (s.kind == "meter") {
      EXPECT_EQ(s.identity, "HEWLETT-PACKARD,34401A,0,11-5-2") << s.name;
    }
    if (s.kind == "stage") {
      ASSERT_TRUE(s.position_deg.has_value()) << s.name;
      EXPECT_NEAR(*s.position_deg, 0.0, 1e-9);
      EXPECT_TRUE(contains(s.identity, "unit")) << s.identity;
    }
  }
  EXPECT_TRUE(logged("dmm-x > \\*IDN\\?"));
  EXPECT_FALSE(logged("dmm-x > \\*RST"));  // a probe does not reset the meters
  // The bench is left closed: the simulator sees every client go.
  EXPECT_TRUE(logged("dmm-x ! close"));
  stop_sim();
  EXPECT_NO_THROW(io_->probe());
  for (const auto& s : io_->status()) {
    EXPECT_FALSE(s.connected) << s.name;
    EXPECT_FALSE(s.last_error.empty()) << s.name;
  }
}

// One-off faults at open and configuration are retryable, not the end of the run.
TEST_F(HardwareBenchVsSim, OneOffFaultsAtOpenAndConfigurationAreRetryable) {
  // dmm-x's requests from the simulator's start: 1 *IDN?, 2 *RST;*CLS, 3 *OPC?, 4 SYST:ERR?.
  struct Case {
    int after;
    const char* command;
  };
  for (const Case c : {Case{0, "*IDN?"}, Case{2, "*OPC?"}, Case{3, "SYST:ERR?"}}) {
    // Garbage on the request `after` requests from now: the earlier ones pass.
    add_fault({{"target", "dmm-x"},
               {"kind", "garbage"},
               {"count", 1},
               {"when", {{"after_requests", requests_to("dmm-x") + c.after}}}});
    try {
      io_->open();
      FAIL() << c.command << ": garbage went unnoticed";
    } catch (const BenchFault& f) {
      EXPECT_TRUE(f.retryable()) << f.what();
      EXPECT_EQ(f.instrument(), "dmm-x");
      EXPECT_EQ(f.command(), c.command) << f.what();
    }
    io_->recover("dmm-x");  // reopens a meter that failed half-way through open()
    EXPECT_NO_THROW(io_->open());
  }
  // Garbage on the SYST:ERR? reply after a configuration command.
  add_fault({{"target", "dmm-x"},
             {"kind", "garbage"},
             {"count", 1},
             {"when", {{"after_requests", requests_to("dmm-x") + 1}}}});
  try {
    io_->configure_meters(settings(), 3);
    FAIL() << "garbage on a configuration reply went unnoticed";
  } catch (const BenchFault& f) {
    EXPECT_TRUE(f.retryable()) << f.what();
    EXPECT_EQ(f.command(), "SYST:ERR?");
  }
  io_->recover("dmm-x");  // restores the settings asked for
  EXPECT_EQ(io_->measure({calbench::calibration::Axis::x}).at(0).samples_v.size(), 3u);
}

// A meter timeout_s of 1e308 is a very long timeout, not an overflowed 0 s one.
class HardwareBenchHugeTimeout : public HardwareBenchVsSim {
 protected:
  void customize_bench(ci::BenchConfig& bench) override {
    bench.meters[0].timeout_s = 1e308;
    bench.stages[0].response_timeout_s = 1e308;
  }
};

TEST_F(HardwareBenchHugeTimeout, IsClampedToAnHourNotAnImmediateTimeout) {
  io_->open();  // *IDN?, *OPC?, SYST:ERR? with the query timeout of dmm-x
  io_->home("sweep");
  io_->configure_meters(settings(), 2);
  EXPECT_EQ(io_->measure({calbench::calibration::Axis::x}).at(0).samples_v.size(), 2u);
  for (const auto& s : io_->status()) EXPECT_TRUE(s.last_error.empty()) << s.name << s.last_error;
}

// The simulator's lost INIT (a silence fault on it) with a BUS trigger, where READ? cannot be
// used: *TRG finds nothing to trigger (-211) and FETC? would hand back the old memory.
TEST_F(HardwareBenchVsSim, ALostInitWithABusTriggerIsDetectedAgainstTheSimulator) {
  ci::MeterOptions o;
  o.mains_hz = bench_.mains_frequency_hz;
  o.time_scale = time_scale_;
  o.timeouts.query = std::chrono::seconds(1);
  ci::Meter34401A meter("dmm-x", ci::parse_scpi_uri(bench_.meters[0].endpoint), o, log_);
  meter.open();
  ci::Meter34401AConfig c;
  c.range_v = 10;
  c.nplc = 1;
  c.sample_count = 3;
  c.trigger_source = ci::TriggerSource::bus;
  meter.configure(c);
  meter.start_measurement();
  const auto first = meter.finish_measurement();
  ASSERT_EQ(first.samples.size(), 3u);
  add_fault({{"target", "dmm-x"}, {"kind", "silence"}, {"count", 1}});  // the next INIT
  meter.start_measurement();
  try {
    (void)meter.finish_measurement();
    FAIL() << "the old memory was taken for new readings";
  } catch (const ci::ScpiError& e) {
    EXPECT_TRUE(e.transient());
    EXPECT_EQ(e.command(), "INIT / *TRG / FETC?");
    EXPECT_TRUE(contains(e.what(), "lost trigger")) << e.what();
    EXPECT_TRUE(contains(e.what(), "-211,\"Trigger ignored\"")) << e.what();
  }
  meter.start_measurement();
  const auto again = meter.finish_measurement();
  ASSERT_EQ(again.samples.size(), 3u);
  EXPECT_NE(again.samples[0].value_v, first.samples[0].value_v);  // noisy: a new measurement
}
