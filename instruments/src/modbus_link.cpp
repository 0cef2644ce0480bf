#include "calbench/instruments/modbus_link.hpp"

#include <modbus.h>

#include <cerrno>
#include <cstdio>
#include <stdexcept>
#include <thread>

#include "calbench/instruments/errors.hpp"

namespace calbench::instruments {
namespace {

constexpr int max_exception_code = 11;  // EMBXGTAR: libmodbus errors above are its own

bool is_exception(int err) {
  return err > MODBUS_ENOBASE && err <= MODBUS_ENOBASE + max_exception_code;
}

}  // namespace

std::string modbus_exception_text(int code) {
  switch (code) {
    case 1:
      return "illegal function";
    case 2:
      return "illegal data address";
    case 3:
      return "illegal data value";
    case 4:
      return "server device failure";
    case 5:
      return "acknowledge";
    case 6:
      return "server device busy";
    case 8:
      return "memory parity error";
    case 10:
      return "gateway path unavailable";
    case 11:
      return "gateway target device failed to respond";
    default:
      return "exception " + std::to_string(code);
  }
}

struct ModbusLink::Impl {
  ModbusUri uri;
  ModbusLinkOptions options;
  std::mutex mutex;
  modbus_t* ctx = nullptr;  // owned; closed and freed in close_locked()
  int reconnects = 0;
  bool ever_connected = false;
  std::shared_ptr<WireLog> log;
  std::string key;

  void event(const std::string& text) const {
    if (log) log->record(key, WireDirection::event, text);
  }

  void close_locked() noexcept {
    if (ctx) {
      modbus_close(ctx);
      modbus_free(ctx);
      ctx = nullptr;
    }
  }

  // Returns an empty string on success, else why it failed.
  std::string connect_locked() {
    close_locked();
    modbus_t* c = nullptr;
    if (const auto* tcp = std::get_if<TcpAddress>(&uri.link)) {
      c = modbus_new_tcp_pi(tcp->host.c_str(), std::to_string(tcp->port).c_str());
    } else {
      const auto& s = std::get<SerialSettings>(uri.link);
      const char parity = s.parity == Parity::none ? 'N' : s.parity == Parity::even ? 'E' : 'O';
      c = modbus_new_rtu(s.device.c_str(), static_cast<int>(s.baud), parity,
                         static_cast<int>(s.data_bits), static_cast<int>(s.stop_bits));
    }
    if (!c) return std::string("cannot create the context: ") + modbus_strerror(errno);
    const auto timeout_us = options.response_timeout.count() * 1000;
    modbus_set_response_timeout(c, static_cast<std::uint32_t>(timeout_us / 1000000),
                                static_cast<std::uint32_t>(timeout_us % 1000000));
    if (modbus_connect(c) == -1) {
      const std::string why = modbus_strerror(errno);
      modbus_free(c);
      return "cannot connect: " + why;
    }
    if (options.rs485 && uri.is_rtu()) {
      // A pty answers ENOTTY: the line still works, only the RS-485 driver mode is missing.
      (void)modbus_rtu_set_serial_mode(c, MODBUS_RTU_RS485);
    }
    ctx = c;
    if (ever_connected) ++reconnects;
    ever_connected = true;
    return {};
  }

  template <typename Request>
  void perform(int unit, std::uint16_t address, std::string_view what, Request&& request) {
    const std::lock_guard lock(mutex);
    const std::string where = std::string(what) + " at " + link_key(uri);
    int reconnect_attempts = 0;
    int timeouts = 0;
    auto delay = options.reconnect_delay;
    std::string last_error;
    std::string first_error;  // what went wrong first: a failed reconnect must not hide it
    while (true) {
      if (!ctx) {
        if (reconnect_attempts > options.max_reconnects) {
          const std::string errors = first_error.empty() || first_error == last_error
                                         ? last_error
                                         : "first " + first_error + "; then " + last_error;
          throw LinkError(where + ": link lost (" + errors + "); " +
                          std::to_string(options.max_reconnects) + " reconnects failed");
        }
        const std::string why = connect_locked();
        if (!why.empty()) {
          event("connect failed: " + why);
          last_error = why;
          if (first_error.empty()) first_error = why;
          ++reconnect_attempts;
          if (reconnect_attempts <= options.max_reconnects) std::this_thread::sleep_for(delay);
          delay *= 2;
          continue;
        }
      }
      modbus_set_slave(ctx, unit);
      errno = 0;
      if (request(ctx) != -1) return;
      const int err = errno;
      if (is_exception(err)) {
        const int code = err - MODBUS_ENOBASE;
        char reg[16];
        std::snprintf(reg, sizeof reg, "0x%04X", address);
        throw ModbusExceptionError(where + ": Modbus exception " + std::to_string(code) + " (" +
                                       modbus_exception_text(code) + ") at register " + reg,
                                   address, code);
      }
      last_error = modbus_strerror(err);
      const bool garbled = err == EMBBADCRC || err == EMBBADDATA || err == EMBBADSLAVE ||
                           err == EMBMDATA || err == EMBBADEXC;
      if (err == ETIMEDOUT || garbled) {
        modbus_flush(ctx);  // a late answer must not be taken for the next one
        if (++timeouts <= options.timeout_retries) {
          event(std::string(what) + ": " + last_error + "; sent again");
          continue;
        }
        last_error = std::to_string(timeouts) + " requests unanswered (" + last_error + ")";
      }
      if (first_error.empty()) first_error = last_error;
      event(std::string(what) + ": " + last_error + "; reconnecting");
      // EPIPE, ECONNRESET, EBADF, ... or repeated timeouts: reopen the link.
      timeouts = 0;
      close_locked();
      ++reconnect_attempts;
      if (reconnect_attempts <= options.max_reconnects) std::this_thread::sleep_for(delay);
      delay *= 2;
    }
  }
};

ModbusLink::ModbusLink(const ModbusUri& uri, ModbusLinkOptions options)
    : key_(link_key(uri)), impl_(std::make_unique<Impl>()) {
  impl_->uri = uri;
  impl_->options = options;
  impl_->key = key_;
}

void ModbusLink::set_wire_log(std::shared_ptr<WireLog> log) {
  const std::lock_guard lock(impl_->mutex);
  impl_->log = std::move(log);
}

ModbusLink::~ModbusLink() { close(); }

void ModbusLink::close() noexcept {
  const std::lock_guard lock(impl_->mutex);
  impl_->close_locked();
}

int ModbusLink::reconnects() const {
  const std::lock_guard lock(impl_->mutex);
  return impl_->reconnects;
}

namespace {

// FC03 or FC04: `count` registers from `address`; a reply of another length is garbled.
template <class Perform>
std::vector<std::uint16_t> read_words(Perform&& perform, bool input, std::uint16_t address,
                                      std::uint16_t count, std::string_view what) {
  if (count == 0 || count > MODBUS_MAX_READ_REGISTERS) {
    throw std::invalid_argument(std::string(what) + ": cannot read " + std::to_string(count) +
                                " registers in one request (1..125)");
  }
  std::vector<std::uint16_t> words(count);
  perform([&](modbus_t* ctx) {
    const int rc = input ? modbus_read_input_registers(ctx, address, count, words.data())
                         : modbus_read_registers(ctx, address, count, words.data());
    if (rc != -1 && rc != count) {
      errno = EMBBADDATA;
      return -1;
    }
    return rc;
  });
  return words;
}

}  // namespace

std::vector<std::uint16_t> ModbusLink::read_registers(int unit, std::uint16_t address,
                                                      std::uint16_t count, std::string_view what) {
  return read_words([&](auto&& request) { impl_->perform(unit, address, what, request); }, false,
                    address, count, what);
}

std::vector<std::uint16_t> ModbusLink::read_input_registers(int unit, std::uint16_t address,
                                                            std::uint16_t count,
                                                            std::string_view what) {
  return read_words([&](auto&& request) { impl_->perform(unit, address, what, request); }, true,
                    address, count, what);
}

void ModbusLink::write_registers(int unit, std::uint16_t address,
                                 std::span<const std::uint16_t> words, std::string_view what) {
  if (words.empty() || words.size() > MODBUS_MAX_WRITE_REGISTERS) {
    throw std::invalid_argument(std::string(what) + ": cannot write " +
                                std::to_string(words.size()) + " registers in one request");
  }
  impl_->perform(unit, address, what, [&](modbus_t* ctx) {
    return modbus_write_registers(ctx, address, static_cast<int>(words.size()), words.data());
  });
}

void ModbusLink::write_coil(int unit, std::uint16_t address, bool on, std::string_view what) {
  impl_->perform(unit, address, what,
                 [&](modbus_t* ctx) { return modbus_write_bit(ctx, address, on ? 1 : 0); });
}

std::shared_ptr<ModbusLink> ModbusLinkPool::get(const ModbusUri& uri, ModbusLinkOptions options) {
  const std::lock_guard lock(mutex_);
  const std::string key = link_key(uri);
  if (auto existing = links_[key].lock()) return existing;
  auto link = std::make_shared<ModbusLink>(uri, options);
  links_[key] = link;
  return link;
}

}  // namespace calbench::instruments
