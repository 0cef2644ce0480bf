// Errors of the instrument drivers. Every message names the instrument (its configured name
// and endpoint), the operation and the cause, so that a journal line is enough to act on.
#pragma once

#include <cstdint>
#include <stdexcept>
#include <string>

namespace calbench::instruments {

class InstrumentError : public std::runtime_error {
 public:
  explicit InstrumentError(const std::string& message, std::string command = {})
      : std::runtime_error(message), command_(std::move(command)) {}
  // The command or register the instrument was doing ("READ?", "write 0x0058 (target)",
  // "connect"); empty when the caller must say.
  const std::string& command() const { return command_; }
  // Set by the layer that knows it, on the way up (the dynamic type is kept by `throw;`).
  void set_command(std::string command) { command_ = std::move(command); }

 private:
  std::string command_;
};

// The link failed: cannot open or connect, the peer closed, an I/O error.
class TransportError : public InstrumentError {
 public:
  using InstrumentError::InstrumentError;
};

// No (complete) reply within the deadline.
class TimeoutError : public TransportError {
 public:
  using TransportError::TransportError;
};

// The meter answered, but not as it should: an entry in its error queue, a refused identity,
// a reply that does not parse. command() is the SCPI command concerned.
// transient(): a reply garbled on the line, a protocol slip (-410, -420, -230 data stale,
// -213 INIT ignored) or a lost trigger: another attempt after a device clear may work. An
// identity that is not a 34401A or a setting the meter refuses is not transient.
class ScpiError : public InstrumentError {
 public:
  ScpiError(const std::string& message, std::string command, bool transient = false)
      : InstrumentError(message, std::move(command)), transient_(transient) {}
  bool transient() const { return transient_; }

 private:
  bool transient_;
};

class StageError : public InstrumentError {
 public:
  using InstrumentError::InstrumentError;
};

// A move outside the soft limits, rejected before anything was sent.
class SoftLimitError : public StageError {
 public:
  using StageError::StageError;
};

// The stage reports an alarm: code() from its alarm register at address().
class StageAlarmError : public StageError {
 public:
  StageAlarmError(const std::string& message, std::uint16_t address, std::int64_t code)
      : StageError(message), address_(address), code_(code) {}
  std::uint16_t address() const { return address_; }
  std::int64_t code() const { return code_; }

 private:
  std::uint16_t address_;
  std::int64_t code_;
};

// The stage answered a request with a Modbus exception (1 illegal function, 2 illegal data
// address, 3 illegal data value, 4 server failure, 6 busy, ...).
class ModbusExceptionError : public StageError {
 public:
  ModbusExceptionError(const std::string& message, std::uint16_t address, int code)
      : StageError(message), address_(address), code_(code) {}
  std::uint16_t address() const { return address_; }
  int code() const { return code_; }
  // 5 (acknowledge: accepted, still working) and 6 (server device busy) ask the client to try
  // again later (Modbus Application Protocol v1.1b3, section 7); 11 (gateway target failed to
  // respond) is a timeout behind a gateway.
  bool transient() const { return code_ == 5 || code_ == 6 || code_ == 11; }

 private:
  std::uint16_t address_;
  int code_;
};

// A move refused because the drive's homed bit reads 0 (it restarted, or was never homed).
class StageNotHomedError : public StageError {
 public:
  using StageError::StageError;
};

// A move or homing that did not finish in its time (a stall), or a miss after every retry.
class StageTimeoutError : public StageError {
 public:
  using StageError::StageError;
};

// The Modbus link is gone and reconnecting did not bring it back.
class LinkError : public StageError {
 public:
  using StageError::StageError;
};

// A move or homing interrupted by request_abort(); the stage was told to stop.
class StageAbortedError : public StageError {
 public:
  using StageError::StageError;
};

}  // namespace calbench::instruments
