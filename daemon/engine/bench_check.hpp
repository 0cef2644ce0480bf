// What can be checked of a bench without talking to its instruments: the serial ports the
// machine has (/dev/serial/by-id), and whether each serial endpoint of the config names a
// device that is there and that this process may open. `calbench bench` and GET /api/v1/bench
// show them beside the probe's results.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "calbench/instruments/bench_config.hpp"

namespace calbench::daemon {

struct SerialPort {
  std::string by_id;   // /dev/serial/by-id/usb-FTDI_..._A10K3ZQX-if00-port0
  std::string device;  // what it points at: /dev/ttyUSB0
};

// The links of `dir` (default /dev/serial/by-id), sorted; empty when there is none (no USB
// serial adapter plugged in, or no udev).
std::vector<SerialPort> serial_ports(const std::filesystem::path& dir = "/dev/serial/by-id");

struct BenchProblem {
  std::string where;   // the JSON pointer in the bench config ("/meters/1/endpoint")
  std::string reason;  // why, and what to do
  // An error makes the bench not ready; a warning is advice (a /dev/ttyUSBn name that can
  // change at the next plug-in).
  bool error = true;
};

// Checks the serial endpoints of a parsed config: the device exists and is a character device,
// this process can read and write it, no two instruments share a point-to-point line (two
// Modbus stages may share an RTU bus with the same settings and distinct unit ids), and a
// /dev/ttyUSBn or /dev/ttyACMn name is reported with the stable /dev/serial/by-id name.
std::vector<BenchProblem> check_bench(const instruments::BenchConfig& bench,
                                      const std::vector<SerialPort>& ports);

struct InstrumentStatus;
// Ready for a run: every instrument connected without an error or alarm (a meter identified,
// a stage with a position), and no error among the problems.
bool bench_ready(const std::vector<InstrumentStatus>& instruments,
                 const std::vector<BenchProblem>& problems);
// Why not, one line per instrument or problem; empty when ready.
std::vector<std::string> not_ready_reasons(const std::vector<InstrumentStatus>& instruments,
                                           const std::vector<BenchProblem>& problems);

// GET /api/v1/bench's keys for these: instruments, serial_ports, problems, ready, not_ready.
// `probed` false: the instruments were not asked (their rows say so; ready then means the
// config has no error).
nlohmann::json bench_json(const std::vector<InstrumentStatus>& instruments,
                          const std::vector<SerialPort>& ports,
                          const std::vector<BenchProblem>& problems, bool probed = true);

}  // namespace calbench::daemon
