// A scripted fake 34401A for the driver tests: serves one SCPI connection at a time on a
// loopback TCP port or on the master side of a pseudo-terminal, from its own thread. It
// behaves like the meter for what the tests exercise: *IDN?, *RST, *CLS, *OPC?, SYST:REM/LOC
// (550 in local over RS-232), the error queue (-113 for an unknown header, -222 for a bad
// NPLC, -230 for FETC? without INIT), CONF/VOLT/ZERO/TRIG/SAMP, READ?, INIT, FETC?, *TRG,
// Ctrl-C. Faults: stay silent to the next N measurement queries, send an overload.
#pragma once

#include <atomic>
#include <chrono>
#include <condition_variable>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

namespace calbench::test {

class FakeMeter {
 public:
  enum class Link { tcp, pty };
  FakeMeter(Link link, bool rs232_rules);
  ~FakeMeter();
  FakeMeter(const FakeMeter&) = delete;
  FakeMeter& operator=(const FakeMeter&) = delete;

  std::string uri() const;  // tcp://127.0.0.1:PORT[?rs232=1] or serial:///dev/pts/N
  void set_identity(std::string identity);
  void set_silent_queries(int count);             // the next count READ?/FETC? get no reply
  void set_overload_sample(int index);            // that sample of every reading reply is 9.9E37
  void set_garbage_reply(bool garbage);           // the next READ?/FETC? reply is garbage
  void set_undefined_header(std::string prefix);  // commands starting so answer -113
  // The next count INIT or READ? lines are lost on the line (received, never executed): the
  // reading memory keeps the previous readings, which FETC? hands back as a real 34401A does.
  void set_dropped_triggers(int count);
  // Each triggered measurement adds 0.1 V x its number (1, 2, ...), so that old readings can
  // be told from new ones.
  void set_numbered_measurements(bool numbered);
  int triggers() const;                       // measurements triggered (INIT or READ? executed)
  std::vector<std::string> commands() const;  // every line received, in order
  // Waits (on a condition variable) until that line has been received.
  bool wait_for_command(const std::string& line, std::chrono::milliseconds timeout) const;
  int connections() const;
  int ctrl_c_count() const;
  bool remote() const;
  std::size_t sample_count() const;
  double nplc() const;

 private:
  void run();
  void serve_bytes(const std::string& bytes, int fd);
  void handle_line(const std::string& line, int fd);
  void handle_command(const std::string& command, int fd);
  void reply(int fd, const std::string& text);
  std::string readings();

  Link link_;
  bool rs232_;
  int listen_fd_ = -1;
  int port_ = 0;
  int master_fd_ = -1;
  int slave_fd_ = -1;
  std::string slave_path_;
  int wake_[2] = {-1, -1};
  std::thread thread_;

  mutable std::mutex mutex_;
  mutable std::condition_variable received_;
  std::string identity_ = "HEWLETT-PACKARD,34401A,0,11-5-2";
  std::vector<std::string> commands_;
  std::vector<std::string> errors_;
  std::string line_;
  int silent_ = 0;
  int overload_index_ = -1;
  bool garbage_ = false;
  std::string undefined_;
  int connections_ = 0;
  int ctrl_c_ = 0;
  bool remote_ = false;
  bool initiated_ = false;
  std::size_t samples_ = 1;
  double nplc_ = 10;
  int reading_counter_ = 0;
  int dropped_triggers_ = 0;
  bool numbered_ = false;
  bool bus_ = false;
  int triggers_ = 0;
  std::string memory_;  // the last triggered readings
};

}  // namespace calbench::test
