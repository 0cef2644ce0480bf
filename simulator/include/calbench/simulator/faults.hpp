// Faults injected into the simulated instruments, from --faults FILE or the control endpoint.
// A fault targets one instrument (a stage or a meter by name), has a kind, and fires on the
// requests for which its condition holds (all given conditions together):
//   after_requests N   the instrument's requests after the first N (request N+1 onwards)
//   at_time_s T        requests at or after T real seconds since the simulator started
//   stage S, at_deg A  while stage S is within tolerance_deg (default 0.5) of A degrees
// and affects `count` such requests (default 1; 0: every one from then on).
// Kinds: drop (close the connection), delay (delay_s), garbage, truncate, silence (no reply),
// overload (meters: readings read 9.9E37), exception (stages: Modbus exception `code`,
// default 4), stall (stages: the motion freezes, never in position), alarm (stages: the drive
// stops with alarm `code`, default 2), sensor_failure (the environment sensor: its element
// fails, and its registers report the profile's failure count, or a temperature out of every
// range, until the fault is cleared; `count` does not apply). The environment sensor takes the
// link's kinds too (drop, delay, garbage, truncate, silence, exception). For stall and alarm the
// stage condition is the stage itself and the freeze happens where the motion passes at_deg, or at
// at_time_s, or at the request that meets after_requests.
#pragma once

#include <cstdint>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <string>
#include <vector>

#include "calbench/simulator/sim_bench.hpp"

namespace calbench::simulator {

enum class FaultKind {
  drop,
  delay,
  garbage,
  truncate,
  silence,
  overload,
  exception,
  stall,
  alarm,
  sensor_failure
};

struct FaultCondition {
  std::optional<std::uint64_t> after_requests;
  std::optional<double> at_time_s;
  std::optional<std::string> stage;
  std::optional<double> at_deg;
  double tolerance_deg = 0.5;
};

struct FaultSpec {
  std::string id;
  std::string target;
  FaultKind kind = FaultKind::delay;
  double delay_s = 1.0;
  int code = 0;  // exception code or alarm code; 0: the kind's default
  FaultCondition when;
  std::uint64_t count = 1;  // 0: unlimited
};

// What the server does with one request.
struct FaultAction {
  bool drop = false;
  bool silence = false;
  double delay_s = 0;
  bool garbage = false;
  bool truncate = false;
  bool overload = false;
  std::optional<int> exception_code;
  std::vector<std::string> fired;  // ids, for the log
};

class FaultEngine {
 public:
  explicit FaultEngine(SimBench& bench) : bench_(bench) {}

  // Throws std::invalid_argument naming the field when the spec does not fit the bench.
  std::string add(FaultSpec spec, double now_s);
  void clear();
  // Every request to an instrument goes through here, in order.
  FaultAction on_request(const std::string& target, double now_s);
  std::uint64_t requests(const std::string& target) const;
  nlohmann::json to_json() const;

 private:
  struct Active {
    FaultSpec spec;
    std::uint64_t fired = 0;
    bool armed_on_stage = false;
  };
  bool holds(const FaultCondition& c, const std::string& target, std::uint64_t request_number,
             double now_s) const;

  SimBench& bench_;
  std::vector<Active> faults_;
  std::vector<std::pair<std::string, std::uint64_t>> request_counts_;
  std::uint64_t next_id_ = 1;
};

FaultSpec fault_from_json(const nlohmann::json& j);  // std::invalid_argument naming the key
std::vector<FaultSpec> faults_from_file(const std::string& path);

}  // namespace calbench::simulator
