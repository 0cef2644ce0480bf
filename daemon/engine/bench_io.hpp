// What the engine asks of the bench, and nothing more: the engine never sees Modbus or SCPI.
// The hardware implementation drives the instruments/ drivers; all calls but request_abort()
// and status() come from the engine's one thread (a libmodbus context is not thread safe).
#pragma once

#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "calbench/calibration/types.hpp"

namespace calbench::instruments {
struct BenchConfig;
struct Meter34401AConfig;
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
  bool reference = false;  // the single-sensor reference of `channel` (journaled as ref_x..)
};

// What the bench's environment sensor read.
struct RoomConditions {
  double temperature_degc = 0;
  std::optional<double> relative_humidity_pct;  // nullopt: a temperature-only transmitter
};

struct InstrumentStatus {
  std::string name;
  std::string kind;  // "stage", "meter" or "environment"
  std::string endpoint;
  std::string identity;
  bool connected = false;
  std::optional<double> position_deg;
  std::string channel;
  std::string last_error;
};

// An instrument call that failed, with what the journal needs to say which and how.
// instrument() is always the instrument's configured name; command() is never empty: the SCPI
// command ("READ?", "*IDN?", "SYST:ERR?"), the Modbus register ("write 0x0058 (target)",
// "read 0x0000-0x0005 (position, status, alarm)") or the operation ("connect", "home").
// what() names the instrument, the command and the error; after a reconnect that failed too it
// also carries the first error of the episode ("...; first error: ...").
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
  // Transient, worth another attempt after recover() and a backoff: a timeout, a lost link, a
  // refused connection, a garbled reply, a lost trigger, Modbus exceptions 5 and 6 (and 11).
  // An alarm, a stall, a soft limit, an identity that is not a 34401A, a setting the meter
  // refuses or a value a register cannot hold is not.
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

// A commanded angle of one stage, for move_together.
struct StageTarget {
  std::string stage;
  double target_deg = 0;
};

class BenchIo {
 public:
  virtual ~BenchIo() = default;
  // Connects every instrument; the meters answer *IDN? and are reset. A one-off fault (a
  // timeout, garbage on *IDN?, *OPC? or SYST:ERR?) is a retryable BenchFault naming the
  // command: the caller retries (recover(instrument) then open() again, or just open()).
  virtual void open() = 0;
  virtual std::vector<std::pair<std::string, std::string>> identities() const = 0;
  // The settings are remembered: recover() restores them. A garbled SYST:ERR? reply is
  // retryable, a setting the meter refuses is not.
  virtual void configure_meters(const sequences::MeterSettings& settings, int samples) = 0;
  // The sequence's motion overrides (nullopt: the bench config's value). Validated against
  // what the drive's registers can hold (BenchFault, not retryable, naming the register), then
  // written to the drive's speed and acceleration registers (wire log); every move after it
  // uses them. The engine calls it before the first move and after every recover(stage).
  virtual void set_motion(const std::string& stage, std::optional<double> speed_deg_per_s,
                          std::optional<double> acceleration_deg_per_s2) = 0;
  virtual void home(const std::string& stage) = 0;
  // Resets a latched alarm of the drive (a stall, a following error outlive their cause until
  // reset): the alarm's text ("2 (stall / following error)") when there was one, nullopt when
  // none. BenchFault (not retryable, naming the alarm register) when the alarm stays.
  virtual std::optional<std::string> reset_alarm(const std::string& stage) = 0;
  // The drive's homed bit (a restarted drive forgets its home: it answers a move with alarm 3).
  // A profile without a homed bit (oriental-az) answers false: homing again is always safe.
  virtual bool homed(const std::string& stage) = 0;
  virtual double move(const std::string& stage, double target_deg) = 0;  // measured position
  // Every stage of `targets` at once: each move is commanded, then the drives are polled
  // together until all are in position; returns where each stopped, in the order given. A
  // fault of one stage (a BenchFault naming it) stops the others. This default moves them one
  // after the other (for benches that cannot do better, and the tests' fakes).
  virtual std::vector<double> move_together(const std::vector<StageTarget>& targets) {
    std::vector<double> at;
    for (const StageTarget& t : targets) at.push_back(move(t.stage, t.target_deg));
    return at;
  }
  // move_together(), calling `once_commanded` when every move is commanded and before the first
  // status read, so that what the caller does there happens while the stages turn. This
  // default calls it first and then move_together().
  virtual std::vector<double> move_together(const std::vector<StageTarget>& targets,
                                            const std::function<void()>& once_commanded) {
    once_commanded();
    return move_together(targets);
  }
  // Hands the drives the next move's first leg ahead of it: each drive's state is checked and
  // its target written, nothing moves, so that move_together() to the same targets only has to
  // start the motion. Anything else a drive is asked in between makes its move start afresh; an
  // empty list forgets every preloaded move (a pause). Never throws: the move checks, writes and
  // reports again. Default: nothing.
  virtual void preload_moves(const std::vector<StageTarget>& targets) { (void)targets; }
  // All meters of the channels integrate at once: READ? is sent to every meter (each has its
  // own link), then each reply is read. A lost trigger is detected by the protocol (no reply
  // to READ?: a retryable timeout), never by comparing values; readings are never stale.
  virtual std::vector<ChannelReading> measure(const std::vector<calibration::Axis>& channels) = 0;
  // measure(), calling `once_started` and then preload_moves(then_preload) while the meters
  // integrate: after every READ? is sent and before the first reply is read (the drives and the
  // meters are on links of their own), so that neither delays the meters' start. This default
  // calls it and preloads first, then measures.
  virtual std::vector<ChannelReading> measure(const std::vector<calibration::Axis>& channels,
                                              const std::vector<StageTarget>& then_preload,
                                              const std::function<void()>& once_started) {
    once_started();
    preload_moves(then_preload);
    return measure(channels);
  }
  // After a retryable fault: reconnect the instrument and restore its settings. A meter is
  // reopened (device clear, *IDN?, *RST, then its configuration again), also when it failed in
  // the middle of open(); a stage's link is closed and connected again and the stage's state
  // read. Throws a retryable BenchFault if the instrument is still unreachable (keeping the
  // first error in the message). It does not home: the engine asks homed() and homes.
  virtual void recover(const std::string& instrument) = 0;
  virtual void stop_all() noexcept = 0;
  virtual void request_abort() = 0;  // any thread: a running move stops at once
  virtual void clear_abort() = 0;
  // The environment sensor (the bench config's `environment`): reads the temperature and the
  // humidity now. A BenchFault names the sensor and its registers: a timeout or a lost link is
  // retryable (recover(name) reconnects), a failed sensor element or a value out of the
  // transmitter's range is not. This default: a bench without one (BenchFault, not retryable).
  virtual RoomConditions read_environment() {
    throw BenchFault("the bench has no environment sensor", "environment", "read", false);
  }
  virtual std::vector<InstrumentStatus> status() const = 0;  // any thread
  // Only while no campaign runs (it does nothing while another call is under way): connects
  // every instrument, reads *IDN? of each meter and the position and alarm of each stage,
  // updates status() (connected, identity, position_deg, last_error) and closes them again.
  // Never throws.
  virtual void probe() = 0;
  virtual void close() noexcept = 0;  // meters and Modbus links
};

// What configure_meters() asks of every 34401A for a sequence's meter settings.
instruments::Meter34401AConfig meter_config_of(const sequences::MeterSettings& settings,
                                               int samples);

std::unique_ptr<BenchIo> make_hardware_bench(const instruments::BenchConfig& bench,
                                             std::shared_ptr<instruments::WireLog> wire_log);

}  // namespace calbench::daemon
