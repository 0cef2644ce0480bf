// One unit on a simulated Modbus link: its registers, laid out by what it is (a stage by its
// register-map profile, an environment sensor by its environment profile). What
// modbus_endpoint.cpp asks of each.
#pragma once

#include <modbus/modbus.h>

#include <cstdint>
#include <memory>
#include <string>

#include "calbench/simulator/sim_bench.hpp"

namespace calbench::simulator {

class UnitRegisters {
 public:
  virtual ~UnitRegisters() = default;
  virtual const std::string& name() const = 0;
  virtual modbus_mapping_t* mapping() = 0;
  // The Modbus exception code for a request that this unit refuses, 0 when it is fine.
  virtual int check(const std::uint8_t* pdu, int pdu_length) const = 0;
  // The registers it reports, as of now (before a reply is built).
  virtual void refresh(double now_s) = 0;
  // Acts on what a write put into the registers [address, address + count).
  virtual void written(unsigned address, unsigned count, double now_s) = 0;
};

// The environment sensor's registers: its profile's temperature and humidity registers (input
// or holding, read only), refreshed from the room's model at every request.
std::unique_ptr<UnitRegisters> make_environment_registers(SimBench::SimEnvironment& sensor);

}  // namespace calbench::simulator
