// A line-oriented byte link to a SCPI instrument: a serial port or a TCP socket. Asio stays
// in the implementation. Every operation has a deadline; nothing blocks without one.
#pragma once

#include <chrono>
#include <memory>
#include <string>
#include <string_view>

#include "calbench/instruments/uri.hpp"

namespace calbench::instruments {

class LineTransport {
 public:
  using Duration = std::chrono::steady_clock::duration;

  // Nothing is opened here: open() connects.
  explicit LineTransport(ScpiUri uri);
  ~LineTransport();
  LineTransport(const LineTransport&) = delete;
  LineTransport& operator=(const LineTransport&) = delete;

  // Opens the serial port (with its framing and flow control) or connects the socket.
  // Throws TransportError / TimeoutError naming the endpoint.
  void open(Duration timeout);
  void close() noexcept;
  bool is_open() const;

  // Writes text followed by LF.
  void write_line(std::string_view line, Duration timeout);
  // Writes bytes as they are (e.g. Ctrl-C).
  void write_raw(std::string_view bytes, Duration timeout);
  // Reads up to LF; the LF and a CR before it are removed. TimeoutError when no LF came
  // in time (the partial line stays buffered until discard_input()).
  std::string read_line(Duration timeout);
  // Drops everything received and not yet read (the buffer and, for a tty, the OS queue).
  void discard_input() noexcept;

  const ScpiUri& uri() const;
  std::string endpoint() const;  // to_string(uri())

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace calbench::instruments
