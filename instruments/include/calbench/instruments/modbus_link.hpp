// One Modbus connection (a TCP socket or an RTU line) with its own libmodbus context, shared
// by every stage on it (each with its unit id). All requests go through the link's mutex, so
// the context is never used by two threads at once. A request that times out is resent a few
// times; link loss (EPIPE, ECONNRESET, ... or repeated timeouts) closes the context and
// reconnects a bounded number of times before LinkError. Exceptions are ModbusExceptionError.
// libmodbus stays in the implementation.
#pragma once

#include <chrono>
#include <cstdint>
#include <map>
#include <memory>
#include <mutex>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "calbench/instruments/uri.hpp"
#include "calbench/instruments/wire_log.hpp"

namespace calbench::instruments {

struct ModbusLinkOptions {
  std::chrono::milliseconds response_timeout{500};
  int timeout_retries = 1;  // resends after a timeout before the link counts as lost
  int max_reconnects = 3;   // per request
  std::chrono::milliseconds reconnect_delay{100};  // doubled after each failed attempt
  bool rs485 = false;  // RTU: ask the kernel for RS-485 mode (ENOTTY on a pty: ignored)
};

class ModbusLink {
 public:
  // uri names the link; its unit id is not used (each request names its unit).
  explicit ModbusLink(const ModbusUri& uri, ModbusLinkOptions options = {});
  ~ModbusLink();
  ModbusLink(const ModbusLink&) = delete;
  ModbusLink& operator=(const ModbusLink&) = delete;

  // what is the caller's context for errors, e.g. "stage 'sweep' (unit 1): reading status".
  std::vector<std::uint16_t> read_registers(int unit, std::uint16_t address, std::uint16_t count,
                                            std::string_view what);
  // FC04: input registers (read-only measurements, as T/RH transmitters have them).
  std::vector<std::uint16_t> read_input_registers(int unit, std::uint16_t address,
                                                  std::uint16_t count, std::string_view what);
  void write_registers(int unit, std::uint16_t address, std::span<const std::uint16_t> words,
                       std::string_view what);
  // FC05: one coil on or off.
  void write_coil(int unit, std::uint16_t address, bool on, std::string_view what);

  void close() noexcept;  // the next request connects again
  // Link events (timeouts resent, reconnects, connect failures) go here under the link key.
  void set_wire_log(std::shared_ptr<WireLog> log);
  const std::string& key() const { return key_; }  // link_key(uri)
  int reconnects() const;                          // how many times the link was reopened

 private:
  struct Impl;
  std::string key_;
  std::unique_ptr<Impl> impl_;
};

// Hands out one ModbusLink per link key, so stages on one RS-485 line or one TCP connection
// share it. Thread safe.
class ModbusLinkPool {
 public:
  std::shared_ptr<ModbusLink> get(const ModbusUri& uri, ModbusLinkOptions options = {});

 private:
  std::mutex mutex_;
  std::map<std::string, std::weak_ptr<ModbusLink>> links_;
};

std::string modbus_exception_text(int code);  // 2 -> "illegal data address"

}  // namespace calbench::instruments
