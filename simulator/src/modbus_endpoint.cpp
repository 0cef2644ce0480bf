// Stages on Modbus: a TCP server for many clients (select-style, one libmodbus context, the
// socket switched per request, dispatch on the unit id) or RTU on a pseudo-terminal. Replies are
// built by libmodbus into a socketpair, so that a fault can delay, garble or truncate them.
#include <modbus/modbus.h>
#include <sys/socket.h>
#include <unistd.h>

#include <spdlog/spdlog.h>
#include <cerrno>
#include <cmath>
#include <cstring>
#include <map>
#include <optional>
#include <stdexcept>

#include "calbench/instruments/register_map.hpp"
#include "calbench/instruments/uri.hpp"
#include "calbench/simulator/endpoints.hpp"
#include "calbench/simulator/net.hpp"
#include "modbus_unit.hpp"
#include "tcp_clients.hpp"

namespace calbench::simulator {
namespace {

using instruments::RegisterMapProfile;
using instruments::StageAction;
using instruments::StageField;

struct ModbusDeleter {
  void operator()(modbus_t* ctx) const { modbus_free(ctx); }
};
struct MappingDeleter {
  void operator()(modbus_mapping_t* m) const { modbus_mapping_free(m); }
};

std::uint16_t be16(const std::uint8_t* p) { return static_cast<std::uint16_t>(p[0] << 8 | p[1]); }

// One stage's registers, laid out by its profile.
class StageRegisters final : public UnitRegisters {
 public:
  explicit StageRegisters(SimBench::SimStage& stage)
      : stage_(stage), profile_(stage.config->profile) {
    if (!profile_.command_coils.empty())
      throw std::runtime_error("stage " + name() + ": profile '" + profile_.name +
                               "' commands through coils (FC05), which the simulator does not "
                               "model; config/README.md");
    first_ = profile_.first_address();
    end_ = profile_.end_address();
    mapping_.reset(modbus_mapping_new_start_address(0, 0, 0, 0, first_, end_ - first_, 0, 0));
    if (!mapping_) throw std::runtime_error("stage " + name() + ": modbus_mapping_new failed");
    put(StageField::target, stage_.model.target_counts());
    put(StageField::speed, stage_.model.speed_counts_per_s());
    put(StageField::acceleration, stage_.model.acceleration_counts_per_s2());
    put(StageField::deceleration, stage_.model.acceleration_counts_per_s2());
  }

  const std::string& name() const override { return stage_.config->name; }
  modbus_mapping_t* mapping() override { return mapping_.get(); }

  // Exception code for a request that touches bad registers, 0 when it is fine.
  int check(const std::uint8_t* pdu, int pdu_length) const override {
    const int fc = pdu[0];
    auto in_map = [&](unsigned addr, unsigned nb) {
      return nb > 0 && addr >= first_ && addr + nb <= end_;
    };
    auto writable = [&](unsigned addr, unsigned nb) {
      if (!in_map(addr, nb)) return false;
      for (unsigned a = addr; a < addr + nb; ++a) {
        if (is_command_register(a)) continue;
        const auto f = profile_.field_at(static_cast<std::uint16_t>(a));
        if (!f || profile_.at(*f).read_only) return false;
      }
      return true;
    };
    if (pdu_length < 5) return MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
    switch (fc) {
      case MODBUS_FC_READ_HOLDING_REGISTERS:
        return in_map(be16(pdu + 1), be16(pdu + 3)) ? 0 : MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS;
      case MODBUS_FC_WRITE_SINGLE_REGISTER:
        return writable(be16(pdu + 1), 1) ? 0 : MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS;
      case MODBUS_FC_WRITE_MULTIPLE_REGISTERS:
        return writable(be16(pdu + 1), be16(pdu + 3)) ? 0 : MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS;
      case MODBUS_FC_WRITE_AND_READ_REGISTERS:
        if (pdu_length < 9) return MODBUS_EXCEPTION_ILLEGAL_DATA_VALUE;
        return in_map(be16(pdu + 1), be16(pdu + 3)) && writable(be16(pdu + 5), be16(pdu + 7))
                   ? 0
                   : MODBUS_EXCEPTION_ILLEGAL_DATA_ADDRESS;
      default:
        return MODBUS_EXCEPTION_ILLEGAL_FUNCTION;
    }
  }

  // The registers the drive reports, as of now.
  void refresh(double now_s) override {
    const StageModel& m = stage_.model;
    put(StageField::position, m.position_counts(now_s));
    instruments::StageStatus st;
    st.ready = m.ready(now_s);
    st.moving = m.moving(now_s);
    st.in_position = m.in_position(now_s);
    st.homed = m.homed(now_s);
    st.alarm = m.alarm(now_s) != StageAlarm::none;
    st.busy = m.moving(now_s);
    put(StageField::status, profile_.encode_status(st));
    put(StageField::alarm, static_cast<std::int64_t>(m.alarm(now_s)));
  }

  // Acts on what a write put into the registers (addresses [addr, addr + nb)).
  void written(unsigned addr, unsigned nb, double now_s) override {
    std::map<StageField, bool> touched;
    for (unsigned a = addr; a < addr + nb; ++a)
      if (const auto f = profile_.field_at(static_cast<std::uint16_t>(a))) touched[*f] = true;
    StageModel& m = stage_.model;
    if (touched.contains(StageField::speed)) m.set_speed(get(StageField::speed));
    if (touched.contains(StageField::acceleration))
      m.set_acceleration(get(StageField::acceleration));
    // An action with a register of its own (Leadshine's alarm reset): its code, then 0.
    for (const auto& [action, address] : profile_.command_registers) {
      if (address < addr || address >= addr + nb) continue;
      const std::uint16_t word = mapping_->tab_registers[address - first_];
      for (StageAction a : profile_.decode_command_at(address, word)) act(a, now_s);
      mapping_->tab_registers[address - first_] = 0;
    }
    if (touched.contains(StageField::command)) {
      const std::uint32_t word = static_cast<std::uint32_t>(get(StageField::command));
      const std::uint16_t at = profile_.at(StageField::command).address;
      std::vector<StageAction> actions;
      if (profile_.command_style == instruments::CommandStyle::code) {
        actions = profile_.decode_command_at(at, word);
        if (actions.empty() && word != 0) {
          spdlog::warn("stage {}: bad command {}: alarm 4", name(), word);
          m.raise_alarm(now_s, StageAlarm::bad_command);
        }
        put(StageField::command, 0);  // reads 0 once taken
      } else {
        actions = profile_.decode_command_at(at, word & ~last_command_word_);  // rising edges
        last_command_word_ = word;
      }
      for (StageAction a : actions) act(a, now_s);
    }
    if (touched.contains(StageField::trigger) && get(StageField::trigger) == 1) {
      act(StageAction::move, now_s);
      put(StageField::trigger, 0);
    }
  }

 private:
  void act(StageAction a, double now_s) {
    StageModel& m = stage_.model;
    StageAlarm alarm = StageAlarm::none;
    switch (a) {
      case StageAction::move:
        alarm = m.move_to(now_s, get(StageField::target));
        // Every move is a debug line, a refused one is news: the log file is written from
        // this, the only, thread, and while a write waits for a busy disk every stage and
        // meter waits.
        if (alarm == StageAlarm::none)
          spdlog::debug("stage {}: move to {} counts", name(), get(StageField::target));
        else
          spdlog::info("stage {}: move to {} counts refused: alarm {}", name(),
                       get(StageField::target), static_cast<int>(alarm));
        break;
      case StageAction::home:
        alarm = m.home(now_s);
        spdlog::debug("stage {}: home", name());
        break;
      case StageAction::stop:
        m.stop(now_s);
        break;
      case StageAction::reset_alarm:
        m.reset_alarm(now_s);
        break;
    }
  }

  bool is_command_register(unsigned address) const {
    for (const auto& [action, a] : profile_.command_registers)
      if (a == address) return true;
    return false;
  }

  // Position, target, speed and acceleration are counts, counts/s, counts/s^2 here; their
  // registers may hold another unit (rpm, ms per 1000 rpm) or a scale.
  static bool has_unit(StageField f) {
    return f == StageField::target || f == StageField::position || f == StageField::speed ||
           f == StageField::acceleration || f == StageField::deceleration;
  }

  void put(StageField f, std::int64_t value) {
    if (!profile_.has(f)) return;
    const instruments::RegisterField& field = profile_.at(f);
    std::vector<std::uint16_t> words;
    try {
      words = instruments::encode_field(
          field, has_unit(f) ? profile_.register_value(f, static_cast<double>(value)) : value);
    } catch (const std::exception&) {
      words = instruments::encode_field(field, 0);
    }
    for (std::size_t i = 0; i < words.size(); ++i)
      mapping_->tab_registers[field.address - first_ + i] = words[i];
  }

  std::int64_t get(StageField f) const {
    if (!profile_.has(f)) return 0;
    const instruments::RegisterField& field = profile_.at(f);
    const std::int64_t held = instruments::decode_field(
        field, std::span<const std::uint16_t>(mapping_->tab_registers + (field.address - first_),
                                              field.register_count()));
    if (!has_unit(f) || held == 0) return held;  // 0 ms per 1000 rpm: nothing written yet
    return std::llround(profile_.counts_value(f, held));
  }

  SimBench::SimStage& stage_;
  const RegisterMapProfile& profile_;
  unsigned first_ = 0, end_ = 0;
  std::unique_ptr<modbus_mapping_t, MappingDeleter> mapping_;
  std::uint32_t last_command_word_ = 0;
};

class ModbusEndpoint final : public Endpoint {
 public:
  ModbusEndpoint(EventLoop& loop, SimBench& bench, FaultEngine& faults, const std::string& link_uri,
                 std::vector<ModbusUnit> units)
      : loop_(loop), bench_(bench), faults_(faults), uri_(instruments::parse_modbus_uri(link_uri)) {
    for (const ModbusUnit& u : units) {
      if (u.stage)
        units_.emplace(u.unit, std::make_unique<StageRegisters>(*u.stage));
      else
        units_.emplace(u.unit, make_environment_registers(*u.environment));
      unit_of_[u.name()] = u.unit;
    }
    int pair[2];
    if (socketpair(AF_UNIX, SOCK_STREAM | SOCK_CLOEXEC | SOCK_NONBLOCK, 0, pair) != 0)
      throw std::runtime_error(std::string("socketpair: ") + std::strerror(errno));
    reply_in_ = Fd(pair[0]);
    reply_out_ = Fd(pair[1]);
    const std::string what = "Modbus link " + link_uri;
    if (uri_.is_tcp()) {
      auto& tcp = std::get<instruments::TcpAddress>(uri_.link);
      ctx_.reset(modbus_new_tcp("127.0.0.1", 502));  // address unused: we own the sockets
      tcp_.emplace(
          loop_, tcp, what, [this](int fd) { on_readable(fd); },
          [this](int fd) {
            spdlog::info("Modbus {}: client connected (fd {})", instruments::link_key(uri_), fd);
          });
    } else {
      auto& serial = std::get<instruments::SerialSettings>(uri_.link);
      pty_ = open_pty(serial.device, what);
      const char parity = serial.parity == instruments::Parity::even  ? 'E'
                          : serial.parity == instruments::Parity::odd ? 'O'
                                                                      : 'N';
      ctx_.reset(modbus_new_rtu(pty_->slave_path.c_str(), static_cast<int>(serial.baud), parity,
                                static_cast<int>(serial.data_bits),
                                static_cast<int>(serial.stop_bits)));
      serial.device = pty_->link_path.empty() ? pty_->slave_path : pty_->link_path;
      loop_.watch(pty_->master.get(), [this] { on_readable(pty_->master.get()); });
    }
    if (!ctx_) throw std::runtime_error(what + ": cannot create a libmodbus context");
    spdlog::info("Modbus link listening on {}", instruments::link_key(uri_));
  }

  ~ModbusEndpoint() override {
    if (pty_) loop_.unwatch(pty_->master.get());
    for (auto id : timers_) loop_.cancel(id);
  }

  std::string bound_uri(const std::string& instrument) const override {
    instruments::ModbusUri u = uri_;
    u.unit = unit_of_.at(instrument);
    return instruments::to_string(u);
  }

 private:
  void close_client(int fd) {
    tcp_->close(fd);
    spdlog::info("Modbus {}: connection closed (fd {})", instruments::link_key(uri_), fd);
  }

  // RTU: requests are framed here (their length follows from the function code), not by
  // libmodbus, whose RTU receive drops frames for any unit but one: an RS-485 line carries
  // several stages.
  void on_rtu_bytes() {
    std::uint8_t buf[512];
    const ssize_t n = ::read(pty_->master.get(), buf, sizeof buf);
    if (n <= 0) return;
    const double now = bench_.now_s();
    // A silence longer than a frame gap ends a partial frame (the client gave up on it).
    if (!rtu_input_.empty() && now - rtu_last_byte_s_ > 0.05) {
      spdlog::warn("Modbus {}: {} stray bytes dropped", instruments::link_key(uri_),
                   rtu_input_.size());
      rtu_input_.clear();
    }
    rtu_last_byte_s_ = now;
    rtu_input_.insert(rtu_input_.end(), buf, buf + n);
    for (;;) {
      if (rtu_input_.size() < 2) return;
      std::size_t length = 0;
      switch (rtu_input_[1]) {
        case 1:
        case 2:
        case 3:
        case 4:
        case 5:
        case 6:
          length = 8;
          break;
        case 15:
        case 16:
          if (rtu_input_.size() < 7) return;
          length = 9 + rtu_input_[6];
          break;
        case 23:
          if (rtu_input_.size() < 11) return;
          length = 13 + rtu_input_[10];
          break;
        default:
          spdlog::warn("Modbus {}: function {} cannot be framed: {} bytes dropped",
                       instruments::link_key(uri_), rtu_input_[1], rtu_input_.size());
          rtu_input_.clear();
          return;
      }
      if (rtu_input_.size() < length) return;
      std::vector<std::uint8_t> frame(rtu_input_.begin(),
                                      rtu_input_.begin() + static_cast<long>(length));
      rtu_input_.erase(rtu_input_.begin(), rtu_input_.begin() + static_cast<long>(length));
      if (crc16(frame.data(), length - 2) !=
          static_cast<std::uint16_t>(frame[length - 2] | frame[length - 1] << 8)) {
        spdlog::warn("Modbus {}: CRC error: frame dropped", instruments::link_key(uri_));
        rtu_input_.clear();
        return;
      }
      if (!units_.contains(frame[0])) continue;  // another unit on the line: not ours to answer
      modbus_set_slave(ctx_.get(), frame[0]);
      handle(pty_->master.get(), std::move(frame));
    }
  }

  static std::uint16_t crc16(const std::uint8_t* p, std::size_t n) {
    std::uint16_t crc = 0xFFFF;
    for (std::size_t i = 0; i < n; ++i) {
      crc ^= p[i];
      for (int b = 0; b < 8; ++b)
        crc = (crc & 1) ? static_cast<std::uint16_t>((crc >> 1) ^ 0xA001)
                        : static_cast<std::uint16_t>(crc >> 1);
    }
    return crc;
  }

  void on_readable(int fd) {
    if (pty_) {
      on_rtu_bytes();
      return;
    }
    std::uint8_t query[MODBUS_TCP_MAX_ADU_LENGTH];
    modbus_set_socket(ctx_.get(), fd);
    const int rc = modbus_receive(ctx_.get(), query);
    if (rc <= 0) {
      close_client(fd);
      return;
    }
    handle(fd, std::vector<std::uint8_t>(query, query + rc));
  }

  void handle(int fd, std::vector<std::uint8_t> query) {
    const int header = modbus_get_header_length(ctx_.get());
    const int unit = query[header - 1];
    const auto it = units_.find(unit);
    if (it == units_.end()) {
      spdlog::warn("Modbus {}: request for unit {} which is not on this link",
                   instruments::link_key(uri_), unit);
      reply(fd, query, MODBUS_EXCEPTION_GATEWAY_TARGET, {});
      return;
    }
    UnitRegisters& regs = *it->second;
    const double now = bench_.now_s();
    const FaultAction a = faults_.on_request(regs.name(), now);
    if (a.drop) {
      if (pty_) return;  // a serial line cannot be dropped: unanswered
      close_client(fd);
      return;
    }
    if (a.silence) return;
    if (a.delay_s > 0) {
      const EventLoop::TimerId id = loop_.at(now + a.delay_s, [this, fd, query, a]() {
        if (tcp_ && !tcp_->contains(fd)) return;  // the client left meanwhile
        process(fd, query, a);
      });
      timers_.push_back(id);
      return;
    }
    process(fd, query, a);
  }

  void process(int fd, const std::vector<std::uint8_t>& query, const FaultAction& a) {
    const int header = modbus_get_header_length(ctx_.get());
    const int unit = query[header - 1];
    UnitRegisters& regs = *units_.at(unit);
    if (pty_) modbus_set_slave(ctx_.get(), unit);  // a delayed reply may follow another unit's
    const double now = bench_.now_s();
    const std::uint8_t* pdu = query.data() + header;
    const int pdu_length = static_cast<int>(query.size()) - header - (pty_ ? 2 : 0);
    int exception = a.exception_code.value_or(0);
    if (!exception) exception = regs.check(pdu, pdu_length);
    if (exception) {
      spdlog::info("unit {}: exception {} for function {}", regs.name(), exception, pdu[0]);
      reply(fd, query, exception, a);
      return;
    }
    regs.refresh(now);
    reply(fd, query, 0, a, regs.mapping());
    const int fc = pdu[0];
    if (fc == MODBUS_FC_WRITE_SINGLE_REGISTER) regs.written(be16(pdu + 1), 1, now);
    if (fc == MODBUS_FC_WRITE_MULTIPLE_REGISTERS) regs.written(be16(pdu + 1), be16(pdu + 3), now);
    if (fc == MODBUS_FC_WRITE_AND_READ_REGISTERS) regs.written(be16(pdu + 5), be16(pdu + 7), now);
  }

  // Builds the reply through the socketpair, shapes it, sends it to fd.
  void reply(int fd, const std::vector<std::uint8_t>& query, int exception, const FaultAction& a,
             modbus_mapping_t* mapping = nullptr) {
    modbus_set_socket(ctx_.get(), reply_in_.get());
    if (exception)
      modbus_reply_exception(ctx_.get(), query.data(), static_cast<unsigned>(exception));
    else
      modbus_reply(ctx_.get(), query.data(), static_cast<int>(query.size()), mapping);
    std::string bytes;
    char buf[512];
    for (ssize_t n; (n = ::read(reply_out_.get(), buf, sizeof buf)) > 0;) bytes.append(buf, n);
    if (a.garbage)
      for (std::size_t i = 0; i < bytes.size(); ++i) bytes[i] = static_cast<char>(0xA5 ^ (i * 29));
    if (a.truncate) bytes.resize(bytes.size() / 2);
    if (!write_all(fd, bytes) && !pty_) close_client(fd);
  }

  EventLoop& loop_;
  SimBench& bench_;
  FaultEngine& faults_;
  instruments::ModbusUri uri_;
  std::unique_ptr<modbus_t, ModbusDeleter> ctx_;
  std::map<int, std::unique_ptr<UnitRegisters>> units_;
  std::map<std::string, int> unit_of_;
  std::optional<TcpClients> tcp_;  // a TCP link's clients
  std::optional<Pty> pty_;
  std::vector<std::uint8_t> rtu_input_;
  double rtu_last_byte_s_ = 0;
  Fd reply_in_, reply_out_;
  std::vector<EventLoop::TimerId> timers_;
};

}  // namespace

std::unique_ptr<Endpoint> make_modbus_endpoint(EventLoop& loop, SimBench& bench,
                                               FaultEngine& faults, const std::string& link_uri,
                                               std::vector<ModbusUnit> units) {
  return std::make_unique<ModbusEndpoint>(loop, bench, faults, link_uri, std::move(units));
}

}  // namespace calbench::simulator
