// What the engine asks of the bench, and nothing more: the engine never sees Modbus or SCPI.
// The hardware implementation drives the instruments/ drivers; all calls but request_abort()
// and status() come from the engine's one thread (a libmodbus context is not thread safe).
#pragma once

#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "calbench/calibration/types.hpp"

namespace calbench::instruments {
struct BenchConfig;
class WireLog;
}  // namespace calbench::instruments
namespace calbench::sequences {
struct MeterSettings;
}

namespace calbench::daemon {

struct ChannelReading {
  calibration::Axis channel = calibration::Axis::x;
  std::string meter;
  std::vector<double> samples_v;  // overloads excluded
  std::size_t overloads = 0;
};

struct InstrumentStatus {
  std::string name;
  std::string kind;  // "stage" or "meter"
  std::string endpoint;
  std::string identity;
  bool connected = false;
  std::optional<double> position_deg;
  std::string channel;
  std::string last_error;
};

// An instrument call that failed, with what the journal needs to say which and how.
class BenchFault : public std::runtime_error {
 public:
  BenchFault(const std::string& message, std::string instrument, std::string command,
             bool retryable)
      : std::runtime_error(message),
        instrument_(std::move(instrument)),
        command_(std::move(command)),
        retryable_(retryable) {}
  const std::string& instrument() const { return instrument_; }
  const std::string& command() const { return command_; }
  // A timeout or a lost link, worth another attempt; an alarm or a refused command is not.
  bool retryable() const { return retryable_; }

 private:
  std::string instrument_;
  std::string command_;
  bool retryable_;
};

// The stage stopped because request_abort() was called.
class BenchAborted : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class BenchIo {
 public:
  virtual ~BenchIo() = default;
  virtual void open() = 0;  // connects every instrument; the meters answer *IDN?
  virtual std::vector<std::pair<std::string, std::string>> identities() const = 0;
  virtual void configure_meters(const sequences::MeterSettings& settings, int samples) = 0;
  virtual void home(const std::string& stage) = 0;
  virtual double move(const std::string& stage, double target_deg) = 0;  // measured position
  // All meters of the channels integrate at once.
  virtual std::vector<ChannelReading> measure(const std::vector<calibration::Axis>& channels) = 0;
  // After a retryable fault: reconnect the instrument and restore its settings (a meter is
  // reopened: device clear, *IDN?, *RST, then its configuration again).
  virtual void recover(const std::string& instrument) = 0;
  virtual void stop_all() noexcept = 0;
  virtual void request_abort() = 0;  // any thread: a running move stops at once
  virtual void clear_abort() = 0;
  virtual std::vector<InstrumentStatus> status() const = 0;  // any thread
  virtual void close() noexcept = 0;
};

std::unique_ptr<BenchIo> make_hardware_bench(const instruments::BenchConfig& bench,
                                             std::shared_ptr<instruments::WireLog> wire_log);

}  // namespace calbench::daemon
