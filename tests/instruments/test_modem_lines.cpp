// The 34401A's DTR/DSR handshake (flow=dsrdtr) through the modem-line interface: a fake drives
// DSR (a pseudo-terminal has no modem lines), the bytes go through a real pty.
#include <gtest/gtest.h>

#include <fcntl.h>
#include <poll.h>
#include <unistd.h>

#include <atomic>
#include <chrono>
#include <optional>
#include <thread>

#include "calbench/instruments/errors.hpp"
#include "calbench/instruments/line_transport.hpp"
#include "calbench/instruments/meter_34401a.hpp"
#include "calbench/instruments/modem_lines.hpp"
#include "fake_meter.hpp"
#include "raw_pty.hpp"
#include "test_time.hpp"

namespace ci = calbench::instruments;
using namespace std::chrono_literals;
using calbench::test::FakeMeter;

namespace {

// The lines as the test sets them; shared with the transport through the factory.
struct FakeLines {
  std::atomic<bool> dsr{true};
  std::atomic<bool> dtr{false};
  std::atomic<int> dtr_changes{0};
  std::atomic<int> dsr_reads{0};
};

class FakeModemLines final : public ci::ModemLines {
 public:
  explicit FakeModemLines(std::shared_ptr<FakeLines> lines) : lines_(std::move(lines)) {}
  void set_dtr(bool asserted) override {
    lines_->dtr = asserted;
    ++lines_->dtr_changes;
  }
  bool dsr() override {
    ++lines_->dsr_reads;
    return lines_->dsr;
  }

 private:
  std::shared_ptr<FakeLines> lines_;
};

ci::ModemLinesFactory factory_of(const std::shared_ptr<FakeLines>& lines) {
  return [lines](int, const std::string&) { return std::make_unique<FakeModemLines>(lines); };
}

// A pty pair: the test reads what the transport writes on the master side.
struct Pty {
  calbench::test::RawPty pair = calbench::test::open_raw_pty("modem-lines test");
  const std::string& path = pair.slave_path;
  ~Pty() {
    ::close(pair.master);
    ::close(pair.slave);
  }
  std::string uri(const std::string& flow) const {
    return "serial://" + path + "?baud=9600&data=8&parity=none&stop=2&flow=" + flow;
  }
  // What arrived within `wait`.
  std::string received(std::chrono::milliseconds wait) const {
    std::string out;
    pollfd p{pair.master, POLLIN, 0};
    while (::poll(&p, 1, static_cast<int>(wait.count())) > 0) {
      char buf[256];
      const ssize_t n = ::read(pair.master, buf, sizeof buf);
      if (n <= 0) break;
      out.append(buf, static_cast<std::size_t>(n));
      wait = 50ms;
    }
    return out;
  }
};

// A transport on the pty with the fake lines, DSR as the test sets it, opened.
class Handshake : public ::testing::Test {
 protected:
  ci::LineTransport& open(const std::string& flow, bool dsr) {
    lines->dsr = dsr;
    link.emplace(ci::parse_scpi_uri(pty.uri(flow)), factory_of(lines));
    link->open(1s);
    return *link;
  }
  Pty pty;
  std::shared_ptr<FakeLines> lines = std::make_shared<FakeLines>();
  std::optional<ci::LineTransport> link;
};

}  // namespace

TEST_F(Handshake, DtrIsAssertedWhileOpenAndWritesGoThroughWithDsrTrue) {
  EXPECT_FALSE(lines->dtr);
  ci::LineTransport& link = open("dsrdtr", true);
  EXPECT_TRUE(lines->dtr);
  link.write_line("*IDN?", 1s);
  EXPECT_EQ(pty.received(1000ms), "*IDN?\n");
  EXPECT_GE(lines->dsr_reads, 1);  // checked before the write
  link.close();
  EXPECT_FALSE(lines->dtr);
  EXPECT_EQ(lines->dtr_changes, 2);
}

TEST_F(Handshake, DsrHeldFalseMakesAWriteWaitThenFailNamingTheLine) {
  ci::LineTransport& link = open("dsrdtr", false);
  const auto t0 = std::chrono::steady_clock::now();
  try {
    link.write_line("READ?", 300ms);
    FAIL() << "the write passed with DSR false";
  } catch (const ci::TimeoutError&) {
    FAIL() << "a DSR held false is a link fault, not a reply timeout";
  } catch (const ci::TransportError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(pty.path + ": DSR stayed false for 300 ms"), std::string::npos) << what;
    EXPECT_NE(what.find("input buffer is full or the cable does not carry DSR"), std::string::npos)
        << what;
  }
  EXPECT_GE(std::chrono::steady_clock::now() - t0, 300ms);
  EXPECT_EQ(pty.received(100ms), "");  // nothing was sent
}

TEST_F(Handshake, AWriteWaitsForDsrAndGoesWhenItComes) {
  ci::LineTransport& link = open("dsrdtr", false);
  std::thread meter([&] {
    std::this_thread::sleep_for(150ms);  // the meter empties its buffer
    lines->dsr = true;
  });
  const auto t0 = std::chrono::steady_clock::now();
  link.write_line("SAMP:COUN 5", 2s);
  const auto waited = std::chrono::steady_clock::now() - t0;
  meter.join();
  EXPECT_GE(waited, 150ms);
  EXPECT_EQ(pty.received(1000ms), "SAMP:COUN 5\n");
}

TEST_F(Handshake, TheDeviceClearIsNotHeldBackByDsr) {
  ci::LineTransport& link = open("dsrdtr", false);
  link.write_raw("\x03", 300ms, ci::LineTransport::Pacing::ignore_handshake);
  EXPECT_EQ(pty.received(1000ms), "\x03");
}

TEST_F(Handshake, FlowNoneTouchesNoModemLine) {
  ci::LineTransport& link = open("none", false);
  link.write_line("*RST", 300ms);
  EXPECT_EQ(pty.received(1000ms), "*RST\n");
  EXPECT_EQ(lines->dtr_changes, 0);
  EXPECT_EQ(lines->dsr_reads, 0);
}

TEST(ModemLines, APtyHasNoModemLinesAndSaysSo) {
  Pty pty;
  ci::LineTransport link(ci::parse_scpi_uri(pty.uri("dsrdtr")));  // the tty's own lines
  try {
    link.open(1s);
    FAIL() << "flow=dsrdtr opened on a pty";
  } catch (const ci::TransportError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find(pty.path), std::string::npos) << what;
    EXPECT_NE(what.find("DTR"), std::string::npos) << what;
    EXPECT_NE(what.find("pseudo-terminal"), std::string::npos) << what;
  }
  EXPECT_FALSE(link.is_open());
}

TEST(ModemLines, TheMeterOpensThroughTheHandshakeAndFailsNamingTheLineWithoutIt) {
  FakeMeter fake(FakeMeter::Link::pty, true);
  std::string uri = fake.uri();
  uri.replace(uri.find("flow=none"), 9, "flow=dsrdtr");
  auto lines = std::make_shared<FakeLines>();
  ci::MeterOptions options;
  options.time_scale = 0.0;
  options.deadline_margin_s = 0.3;
  options.timeouts.write = 300ms;
  options.modem_lines = factory_of(lines);
  auto log = std::make_shared<ci::WireLog>();
  {
    ci::Meter34401A meter("dmm-x", ci::parse_scpi_uri(uri), options, log);
    meter.open();
    ci::Meter34401AConfig config;
    config.sample_count = 2;
    meter.configure(config);
    EXPECT_EQ(meter.measure().samples.size(), 2u);
    EXPECT_TRUE(lines->dtr);
  }
  EXPECT_FALSE(lines->dtr);                                // dropped on close
  ASSERT_TRUE(fake.wait_for_command("SYST:LOC", 2000ms));  // the fake reads on its own thread
  lines->dsr = false;
  ci::Meter34401A meter("dmm-x", ci::parse_scpi_uri(uri), options, log);
  const int ctrl_c_before = fake.ctrl_c_count();
  const std::size_t commands_before = fake.commands().size();
  try {
    meter.open();
    FAIL() << "open passed with DSR false";
  } catch (const ci::TransportError& e) {
    const std::string what = e.what();
    EXPECT_NE(what.find("dmm-x"), std::string::npos) << what;
    EXPECT_NE(what.find("'SYST:REM'"), std::string::npos) << what;  // the first command
    EXPECT_NE(what.find(": DSR stayed false for 300 ms"), std::string::npos) << what;
  }
  EXPECT_FALSE(meter.is_open());
  // The device clear went out regardless of DSR; no command did.
  const auto until = std::chrono::steady_clock::now() + calbench::test_support::within(2s);
  while (fake.ctrl_c_count() == ctrl_c_before && std::chrono::steady_clock::now() < until)
    std::this_thread::sleep_for(10ms);
  EXPECT_GT(fake.ctrl_c_count(), ctrl_c_before);
  EXPECT_EQ(fake.commands().size(), commands_before);
}

TEST(ModemLines, FlowNoneAt9600BaudIsWarnedInTheWireLog) {
  FakeMeter fake(FakeMeter::Link::pty, true);  // flow=none at 9600
  auto log = std::make_shared<ci::WireLog>();
  ci::MeterOptions options;
  options.time_scale = 0.0;
  ci::Meter34401A meter("dmm-x", ci::parse_scpi_uri(fake.uri()), options, log);
  meter.open();
  bool warned = false;
  for (const auto& entry : log->entries()) {
    if (entry.text.find("flow=none at 9600 baud") != std::string::npos &&
        entry.text.find("user's guide") != std::string::npos)
      warned = true;
  }
  EXPECT_TRUE(warned);
}
