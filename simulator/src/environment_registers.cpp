// The simulated T/RH transmitter's registers (modbus_unit.hpp).
#include <modbus/modbus.h>

#include <algorithm>
#include <stdexcept>

#include "calbench/instruments/environment_sensor.hpp"
#include "modbus_unit.hpp"

namespace calbench::simulator {
namespace {

using instruments::RegisterTable;
using instruments::ScaledRegister;

struct MappingDeleter {
  void operator()(modbus_mapping_t* m) const { modbus_mapping_free(m); }
};

std::uint16_t be16(const std::uint8_t* p) { return static_cast<std::uint16_t>(p[0] << 8 | p[1]); }

// [first, end) of the registers of one table, empty when the profile has none there.
struct Span {
  unsigned first = 0, end = 0;
  void cover(unsigned address) {
    if (end == first) {
      first = address;
      end = address + 1;
    } else {
      first = std::min(first, address);
      end = std::max(end, address + 1);
    }
  }
  bool holds(unsigned address, unsigned count) const {
    return count > 0 && address >= first && address + count <= end;
  }
};

class EnvironmentRegisters final : public UnitRegisters {
 public:
  explicit EnvironmentRegisters(SimBench::SimEnvironment& sensor)
      : sensor_(sensor), profile_(sensor.config->profile) {
    for (const ScaledRegister* r : registers()) span(r->table).cover(r->address);
    mapping_.reset(modbus_mapping_new_start_address(0, 0, 0, 0, holding_.first,
                                                    holding_.end - holding_.first, input_.first,
                                                    input_.end - input_.first));
    if (!mapping_)
      throw std::runtime_error("environment sensor " + name() + ": modbus_mapping_new failed");
  }

  const std::string& name() const override { return sensor_.config->name; }
  modbus_mapping_t* mapping() override { return mapping_.get(); }

  int check(const std::uint8_t* pdu, int pdu_length) const override {
    if (pdu_length < 5) return MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
    switch (pdu[0]) {
      case MODBUS_FC_READ_INPUT_REGISTERS:
        return input_.holds(be16(pdu + 1), be16(pdu + 3)) ? 0
                                                          : MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS;
      case MODBUS_FC_READ_HOLDING_REGISTERS:
        return holding_.holds(be16(pdu + 1), be16(pdu + 3)) ? 0
                                                            : MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS;
      case MODBUS_FC_WRITE_SINGLE_REGISTER:
      case MODBUS_FC_WRITE_MULTIPLE_REGISTERS:
        return MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS;  // the measurements are read only
      default:
        return MODBUS_EXCEPTION_ILLEGAL_FUNCTION;
    }
  }

  void refresh(double now_s) override {
    const EnvironmentModel& m = sensor_.model;
    if (m.failed()) {
      // The transmitter's failure code where its profile has one; else the most negative
      // count, a temperature outside every transmitter's range.
      const std::int32_t code = profile_.failure_count.value_or(-32768);
      const auto word = static_cast<std::uint16_t>(code & 0xFFFF);
      put(profile_.temperature, word);
      if (profile_.humidity) put(*profile_.humidity, word);
      return;
    }
    put(profile_.temperature, encoded(profile_.temperature, m.temperature_degc(now_s)));
    if (profile_.humidity)
      put(*profile_.humidity, encoded(*profile_.humidity, m.relative_humidity_pct(now_s)));
  }

  void written(unsigned, unsigned, double) override {}

 private:
  std::vector<const ScaledRegister*> registers() const {
    std::vector<const ScaledRegister*> r{&profile_.temperature};
    if (profile_.humidity) r.push_back(&*profile_.humidity);
    return r;
  }
  Span& span(RegisterTable t) { return t == RegisterTable::input ? input_ : holding_; }

  static std::uint16_t encoded(const ScaledRegister& r, double value) {
    try {
      return instruments::encode_scaled(r, value);
    } catch (const std::exception&) {
      return 0;
    }
  }

  void put(const ScaledRegister& r, std::uint16_t word) {
    if (r.table == RegisterTable::input)
      mapping_->tab_input_registers[r.address - input_.first] = word;
    else
      mapping_->tab_registers[r.address - holding_.first] = word;
  }

  SimBench::SimEnvironment& sensor_;
  const instruments::EnvironmentProfile& profile_;
  Span input_, holding_;
  std::unique_ptr<modbus_mapping_t, MappingDeleter> mapping_;
};

}  // namespace

std::unique_ptr<UnitRegisters> make_environment_registers(SimBench::SimEnvironment& sensor) {
  return std::make_unique<EnvironmentRegisters>(sensor);
}

}  // namespace calbench::simulator
