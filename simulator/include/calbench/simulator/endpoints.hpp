// The simulator's endpoints on the wire: a 34401A on SCPI TCP or a pseudo-terminal, a Modbus
// link (TCP server for many clients, or RTU on a pseudo-terminal) serving one or more stages and
// the environment sensor by unit id, and the control endpoint. All run on the one EventLoop.
#pragma once

#include <memory>
#include <string>
#include <vector>

#include "calbench/simulator/event_loop.hpp"
#include "calbench/simulator/faults.hpp"
#include "calbench/simulator/sim_bench.hpp"

namespace calbench::simulator {

class Endpoint {
 public:
  virtual ~Endpoint() = default;
  // The URI actually bound for an instrument served here (port and device filled in).
  virtual std::string bound_uri(const std::string& instrument) const = 0;
};

std::unique_ptr<Endpoint> make_scpi_endpoint(EventLoop& loop, SimBench& bench, FaultEngine& faults,
                                             SimBench::SimMeter& meter);

// A stage or (with stage null) the environment sensor, at its unit id.
struct ModbusUnit {
  int unit;
  SimBench::SimStage* stage = nullptr;
  SimBench::SimEnvironment* environment = nullptr;
  const std::string& name() const {
    return stage ? stage->config->name : environment->config->name;
  }
};
// Every unit must share the link of `link_uri` (instruments::link_key equal).
std::unique_ptr<Endpoint> make_modbus_endpoint(EventLoop& loop, SimBench& bench,
                                               FaultEngine& faults, const std::string& link_uri,
                                               std::vector<ModbusUnit> units);

// Line-oriented JSON on TCP (simulator/README.md, "Control endpoint").
std::unique_ptr<Endpoint> make_control_endpoint(EventLoop& loop, SimBench& bench,
                                                FaultEngine& faults, const std::string& uri);

}  // namespace calbench::simulator
