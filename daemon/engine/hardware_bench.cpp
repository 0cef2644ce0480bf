#include <algorithm>
#include <cctype>
#include <cstdio>
#include <map>
#include <mutex>

#include "bench_io.hpp"
#include "calbench/instruments/bench_config.hpp"
#include "calbench/instruments/durations.hpp"
#include "calbench/instruments/environment_sensor.hpp"
#include "calbench/instruments/errors.hpp"
#include "calbench/instruments/meter_34401a.hpp"
#include "calbench/instruments/modbus_stage.hpp"
#include "calbench/instruments/wire_log.hpp"
#include "calbench/sequences/sequence.hpp"

namespace calbench::daemon {
namespace {

using namespace calbench::instruments;

std::string hex(std::uint32_t word) {
  char buf[16];
  std::snprintf(buf, sizeof buf, "0x%04X", word);
  return buf;
}

// Whether another attempt (after recover() and a backoff) may succeed; see BenchFault.
bool transient(const InstrumentError& e) {
  if (const auto* scpi = dynamic_cast<const ScpiError*>(&e)) return scpi->transient();
  if (const auto* modbus = dynamic_cast<const ModbusExceptionError*>(&e))
    return modbus->transient();
  if (dynamic_cast<const StageNotHomedError*>(&e)) return true;  // home, then move again
  if (dynamic_cast<const LinkError*>(&e)) return true;
  if (dynamic_cast<const StageError*>(&e)) return false;      // alarm, stall, soft limit
  return dynamic_cast<const TransportError*>(&e) != nullptr;  // timeouts too
}

bool link_trouble(const InstrumentError& e) {
  return dynamic_cast<const LinkError*>(&e) || dynamic_cast<const TransportError*>(&e);
}

class HardwareBench final : public BenchIo {
 public:
  HardwareBench(const BenchConfig& bench, std::shared_ptr<WireLog> log) : log_(std::move(log)) {
    const double time_scale = bench.time_scale.value_or(1.0);
    for (const StageConfig& s : bench.stages) {
      StageSlot& slot = stages_[s.name];
      slot.config = s;
      status_.push_back({s.name, "stage", s.endpoint, "", false, std::nullopt, "", ""});
      // A stage the driver cannot be built for stays on the bench with its reason: the
      // daemon keeps running and says why on GET /api/v1/bench and at the first use.
      try {
        StageOptions o;
        o.speed_deg_per_s = s.speed_deg_per_s;
        o.acceleration_deg_per_s2 = s.acceleration_deg_per_s2;
        o.tolerance_deg = s.tolerance_deg;
        o.min_deg = s.soft_limits_deg[0];
        o.max_deg = s.soft_limits_deg[1];
        o.settle_s = 0;  // the engine settles, interruptibly, in its settling state
        // A simulated drive's in-position window is in the bench config; a real drive's is
        // not (0: the reads after the profile's end find it), as in plan.hpp physical_limit.
        if (bench.simulation)
          o.in_position_s = bench.simulation->stage_options(s.name).in_position_settle_s;
        o.time_scale = time_scale;
        if (time_scale < 1.0) o.min_poll = std::chrono::milliseconds(1);
        o.link.response_timeout =
            timeout_from_seconds(s.response_timeout_s, "stage " + s.name + " response_timeout_s");
        const ModbusUri uri = parse_modbus_uri(s.endpoint);
        RegisterMapProfile profile = s.profile;
        profile.counts_per_deg = s.counts_per_deg;
        slot.stage =
            std::make_unique<ModbusStage>(s.name, uri, profile, o, links_.get(uri, o.link), log_);
      } catch (const std::exception& e) {
        slot.broken = std::string("stage ") + s.name + " cannot be driven: " + e.what();
        status_.back().last_error = slot.broken;
      }
    }
    for (const instruments::MeterConfig& m : bench.meters) {
      MeterSlot& slot = meters_[{m.channel, m.reference}];
      slot.config = m;
      status_.push_back({m.name, "meter", m.endpoint, "", false, std::nullopt,
                         std::string(m.reference ? "ref_" : "u_") +
                             char(std::tolower(calibration::name_of(m.channel))),
                         ""});
      try {
        MeterOptions o;
        o.mains_hz = bench.mains_frequency_hz;
        o.time_scale = time_scale;
        o.timeouts.query = timeout_from_seconds(m.timeout_s, "meter " + m.name + " timeout_s");
        slot.meter = std::make_unique<Meter34401A>(m.name, parse_scpi_uri(m.endpoint), o, log_);
      } catch (const std::exception& e) {
        slot.broken = std::string("meter ") + m.name + " cannot be driven: " + e.what();
        status_.back().last_error = slot.broken;
      }
    }
    if (bench.environment) add_environment(*bench.environment);
  }

  ~HardwareBench() override { close(); }

  RoomConditions read_environment() override {
    std::lock_guard io(io_mutex_);
    EnvironmentSensor& sensor = environment_of();
    const EnvironmentReading r =
        guarded(sensor.name(), sensor.read_command(), [&] { return sensor.read(); });
    set_status(sensor.name(), [&](InstrumentStatus& s) { s.identity = sensor.describe(); });
    return {r.temperature_degc, r.relative_humidity_pct};
  }

  void open() override {
    std::lock_guard io(io_mutex_);
    for (auto& [channel, slot] : meters_) open_meter(slot);
    for (auto& [name, slot] : stages_) {
      ModbusStage& stage = stage_of(slot);
      const double deg = guarded(name, "read position", [&] { return stage.position_deg(); });
      set_status(name, [&](InstrumentStatus& s) {
        s.position_deg = deg;
        s.identity = stage.describe();
      });
    }
  }

  std::vector<std::pair<std::string, std::string>> identities() const override {
    std::vector<std::pair<std::string, std::string>> ids;
    for (const auto& [channel, slot] : meters_)
      ids.emplace_back(slot.config.name, slot.meter ? slot.meter->identity() : slot.broken);
    for (const auto& [name, slot] : stages_)
      ids.emplace_back(name, slot.stage ? slot.stage->describe() : slot.broken);
    if (environment_)
      ids.emplace_back(environment_->config.name, environment_->sensor
                                                      ? environment_->sensor->describe()
                                                      : environment_->broken);
    return ids;
  }

  void configure_meters(const sequences::MeterSettings& settings, int samples) override {
    std::lock_guard io(io_mutex_);
    const Meter34401AConfig c = meter_config_of(settings, samples);
    for (auto& [channel, slot] : meters_) {
      slot.wanted = c;
      ready_meter(slot);
    }
  }

  void set_motion(const std::string& name, std::optional<double> speed_deg_per_s,
                  std::optional<double> acceleration_deg_per_s2) override {
    std::lock_guard io(io_mutex_);
    StageSlot& slot = stage_slot(name);
    ModbusStage& stage = stage_of(slot);
    const double speed = speed_deg_per_s.value_or(slot.config.speed_deg_per_s);
    const double accel = acceleration_deg_per_s2.value_or(slot.config.acceleration_deg_per_s2);
    const RegisterMapProfile& p = stage.profile();
    const std::string command =
        "write " + (p.has(StageField::speed) ? hex(p.at(StageField::speed).address) : "?") +
        " (speed), " +
        (p.has(StageField::acceleration) ? hex(p.at(StageField::acceleration).address) : "?") +
        " (acceleration)";
    guarded(name, command, [&] {
      stage.set_motion(speed, accel);
      stage.write_motion();
    });
  }

  void home(const std::string& name) override {
    std::lock_guard io(io_mutex_);
    ModbusStage& stage = stage_of(stage_slot(name));
    guarded(name, "home", [&] { stage.home(); });
    set_status(name, [&](InstrumentStatus& s) { s.position_deg = 0.0; });
  }

  std::optional<std::string> reset_alarm(const std::string& name) override {
    std::lock_guard io(io_mutex_);
    ModbusStage& stage = stage_of(stage_slot(name));
    const RegisterMapProfile& p = stage.profile();
    const std::string command = "read " + hex(p.at(StageField::alarm).address) + " (alarm)";
    const StageState s = guarded(name, command, [&] { return stage.read_state(); });
    if (s.alarm_code == 0 && !s.status.alarm.value_or(false)) return std::nullopt;
    guarded(name, "reset alarm", [&] { stage.reset_alarm(); });
    return p.alarm_text(s.alarm_code);
  }

  bool homed(const std::string& name) override {
    std::lock_guard io(io_mutex_);
    ModbusStage& stage = stage_of(stage_slot(name));
    const std::string command =
        "read " + hex(stage.profile().at(StageField::status).address) + " (status: homed bit)";
    return guarded(name, command, [&] { return stage.homed(); }).value_or(false);
  }

  double move(const std::string& name, double target_deg) override {
    std::lock_guard io(io_mutex_);
    ModbusStage& stage = stage_of(stage_slot(name));
    char command[64];
    std::snprintf(command, sizeof command, "move to %.4f deg", target_deg);
    const MoveResult r = guarded(name, command, [&] { return stage.move_to(target_deg); });
    set_status(name, [&](InstrumentStatus& s) { s.position_deg = r.position_deg; });
    return r.position_deg;
  }

  // Every move is commanded first, then each drive is read when its own schedule says (the
  // earliest due first), one thread and one link at a time: the stages turn at once.
  std::vector<double> move_together(const std::vector<StageTarget>& targets) override {
    return move_together(targets, [] {});
  }

  std::vector<double> move_together(const std::vector<StageTarget>& targets,
                                    const std::function<void()>& once_commanded) override {
    std::lock_guard io(io_mutex_);
    struct Moving {
      const StageTarget* target;
      ModbusStage* stage;
      std::string command;
      MoveProgress progress;
      std::optional<double> at_deg;
    };
    std::vector<Moving> moves;
    for (const StageTarget& t : targets) {
      char command[64];
      std::snprintf(command, sizeof command, "move to %.4f deg", t.target_deg);
      moves.push_back({&t, &stage_of(stage_slot(t.stage)), command, {}, std::nullopt});
    }
    // A fault of one stage stops those already commanded: none is left turning unwatched.
    const auto stop_others = [&](const Moving* failed) {
      for (Moving& m : moves)
        if (&m != failed && m.progress.attempt > 0 && !m.at_deg) {
          try {
            m.stage->stop();
          } catch (const std::exception&) {
          }
        }
    };
    Moving* current = nullptr;
    try {
      for (Moving& m : moves) {
        current = &m;
        m.progress = guarded(m.target->stage, m.command,
                             [&] { return m.stage->start_move(m.target->target_deg); });
      }
      current = nullptr;
      once_commanded();
      for (;;) {
        Moving* due = nullptr;
        for (Moving& m : moves)
          if (!m.at_deg && (!due || m.progress.next_read < due->progress.next_read)) due = &m;
        if (!due) break;
        current = due;
        guarded(due->target->stage, due->command, [&] {
          due->stage->wait_for(due->progress.next_read, "during the " + due->command);
          if (const auto r = due->stage->poll_move(due->progress)) due->at_deg = r->position_deg;
        });
        if (due->at_deg)
          set_status(due->target->stage,
                     [&](InstrumentStatus& s) { s.position_deg = due->at_deg; });
      }
    } catch (...) {
      stop_others(current);
      throw;
    }
    std::vector<double> at;
    for (const Moving& m : moves) at.push_back(*m.at_deg);
    return at;
  }

  void preload_moves(const std::vector<StageTarget>& targets) override {
    std::lock_guard io(io_mutex_);
    preload_moves_locked(targets);
  }

  std::vector<ChannelReading> measure(const std::vector<calibration::Axis>& channels) override {
    std::lock_guard io(io_mutex_);
    return measure_locked(channels, nullptr, nullptr);
  }

  std::vector<ChannelReading> measure(const std::vector<calibration::Axis>& channels,
                                      const std::vector<StageTarget>& next,
                                      const std::function<void()>& once_started) override {
    std::lock_guard io(io_mutex_);
    return measure_locked(channels, &next, &once_started);
  }

  void recover(const std::string& instrument) override {
    std::lock_guard io(io_mutex_);
    for (auto& [channel, slot] : meters_) {
      if (slot.config.name != instrument) continue;
      if (slot.meter) slot.meter->close();
      open_meter(slot);  // also when the last open() failed half-way
      if (slot.wanted) ready_meter(slot);
      return;
    }
    if (environment_ && environment_->config.name == instrument) {
      EnvironmentSensor& sensor = environment_of();
      sensor.close();  // the next request connects again
      guarded(instrument, sensor.read_command(), [&] { (void)sensor.read(); });
      return;
    }
    const auto it = stages_.find(instrument);
    if (it == stages_.end())
      throw BenchFault("no instrument \"" + instrument + "\" on the bench", instrument, "connect",
                       false);
    ModbusStage& stage = stage_of(it->second);
    const StageState s = guarded(instrument, "connect", [&] { return stage.reconnect(); });
    set_status(instrument, [&](InstrumentStatus& st) { st.position_deg = s.position_deg; });
  }

  void stop_all() noexcept override {
    for (auto& [name, slot] : stages_) {
      if (!slot.stage) continue;
      try {
        slot.stage->stop();
      } catch (...) {
      }
    }
  }
  void request_abort() override {
    for (auto& [name, slot] : stages_)
      if (slot.stage) slot.stage->request_abort();
  }
  void clear_abort() override {
    for (auto& [name, slot] : stages_)
      if (slot.stage) slot.stage->clear_abort();
  }
  std::vector<InstrumentStatus> status() const override {
    std::lock_guard lock(status_mutex_);
    return status_;
  }

  void probe() override {
    // Only when nothing else talks to the instruments: a campaign's exchange is never cut in.
    std::unique_lock io(io_mutex_, std::try_to_lock);
    if (!io.owns_lock()) return;
    for (auto& [channel, slot] : meters_) {
      if (!slot.meter || slot.meter->is_open()) continue;  // open: a campaign holds it
      const std::string name = slot.config.name;
      ScpiSession& session = slot.meter->session();
      try {
        session.open();
        const std::string identity = session.query("*IDN?");
        session.close();
        set_status(name, [&](InstrumentStatus& s) {
          s.identity = identity;
          s.connected = true;
          s.last_error.clear();
        });
      } catch (const std::exception& e) {
        session.close();
        set_status(name, [&](InstrumentStatus& s) {
          s.connected = false;
          s.last_error = e.what();
        });
      }
    }
    for (auto& [name, slot] : stages_) {
      if (!slot.stage) continue;
      try {
        const StageState s = slot.stage->read_state();
        const std::string alarm = s.alarm_code != 0 || s.status.alarm.value_or(false)
                                      ? "alarm " + slot.stage->profile().alarm_text(s.alarm_code) +
                                            " in register " +
                                            hex(slot.stage->profile().at(StageField::alarm).address)
                                      : "";
        set_status(name, [&](InstrumentStatus& st) {
          st.identity = slot.stage->describe();
          st.connected = true;
          st.position_deg = s.position_deg;
          st.last_error = alarm;
        });
      } catch (const std::exception& e) {
        set_status(name, [&](InstrumentStatus& st) {
          st.connected = false;
          st.last_error = e.what();
        });
      }
    }
    probe_environment();
    for (auto& [name, slot] : stages_)
      if (slot.stage) slot.stage->link()->close();
    if (environment_ && environment_->sensor) environment_->sensor->close();
  }

  void close() noexcept override {
    for (auto& [channel, slot] : meters_)
      if (slot.meter) slot.meter->close();
    for (auto& [name, slot] : stages_)
      if (slot.stage) slot.stage->link()->close();
    if (environment_ && environment_->sensor) environment_->sensor->close();
  }

 private:
  // Never throws, whatever a drive answers: it runs between a position's READ? and their
  // replies, and a preloaded move only saves requests (the move checks, writes and reports
  // again).
  void preload_moves_locked(const std::vector<StageTarget>& targets) noexcept {
    for (auto& [name, slot] : stages_)
      if (slot.stage && std::none_of(targets.begin(), targets.end(),
                                     [&](const StageTarget& t) { return t.stage == name; }))
        slot.stage->forget_prepared_move();
    for (const StageTarget& t : targets) {
      const auto it = stages_.find(t.stage);
      if (it == stages_.end() || !it->second.stage) continue;
      try {
        it->second.stage->prepare_move(t.target_deg);
      } catch (...) {
        it->second.stage->forget_prepared_move();
      }
    }
  }

  // With `next`, the moves are preloaded once every READ? is sent.
  std::vector<ChannelReading> measure_locked(const std::vector<calibration::Axis>& channels,
                                             const std::vector<StageTarget>* next,
                                             const std::function<void()>* once_started) {
    std::vector<MeterSlot*> slots;
    std::vector<std::pair<calibration::Axis, bool>> read;  // (channel, reference) of each slot
    for (calibration::Axis c : channels) {
      const auto it = meters_.find({c, false});
      if (it == meters_.end()) {
        const std::string channel = std::string("u_") + char(std::tolower(calibration::name_of(c)));
        throw BenchFault("no meter reads channel " + channel, channel, "READ?", false);
      }
      slots.push_back(&it->second);
      read.emplace_back(c, false);
    }
    // A channel's single-sensor reference (metrology: the noise gain) integrates with it.
    for (calibration::Axis c : channels)
      if (const auto it = meters_.find({c, true}); it != meters_.end()) {
        slots.push_back(&it->second);
        read.emplace_back(c, true);
      }
    // A meter whose link was closed by an earlier error is reopened and configured first.
    for (MeterSlot* s : slots) ready_meter(*s);
    // READ? to all, then each reply: the meters of one position integrate together.
    std::size_t started = 0;
    try {
      for (; started < slots.size(); ++started) {
        Meter34401A& m = *slots[started]->meter;
        guarded(m.name(), "READ?", [&] { m.start_measurement(); });
      }
      if (once_started) (*once_started)();
      if (next) preload_moves_locked(*next);
      std::vector<ChannelReading> readings;
      for (std::size_t i = 0; i < slots.size(); ++i) {
        Meter34401A& m = *slots[i]->meter;
        const Measurement r = guarded(m.name(), "READ?", [&] { return m.finish_measurement(); });
        readings.push_back(
            {read[i].first, m.name(), r.valid_values_v(), r.overload_count(), read[i].second});
      }
      return readings;
    } catch (...) {
      // No meter is left with a reply due: the next measurement starts clean.
      for (std::size_t i = 0; i < started; ++i) {
        Meter34401A& m = *slots[i]->meter;
        if (!m.measurement_started()) continue;
        try {
          m.abort_measurement();
        } catch (const std::exception&) {
        }
      }
      throw;
    }
  }

  struct EnvironmentSlot {
    EnvironmentConfig config;
    std::unique_ptr<EnvironmentSensor> sensor;
    std::string broken;  // why there is no driver
  };

  void add_environment(const EnvironmentConfig& e) {
    environment_.emplace();
    environment_->config = e;
    status_.push_back({e.name, "environment", e.endpoint, "", false, std::nullopt, "", ""});
    try {
      ModbusLinkOptions o;
      o.response_timeout =
          timeout_from_seconds(e.response_timeout_s, "environment response_timeout_s");
      const ModbusUri uri = parse_modbus_uri(e.endpoint);
      environment_->sensor =
          std::make_unique<EnvironmentSensor>(e.name, uri, e.profile, links_.get(uri, o));
      if (log_) environment_->sensor->link()->set_wire_log(log_);
    } catch (const std::exception& ex) {
      environment_->broken = "environment sensor " + e.name + " cannot be driven: " + ex.what();
      status_.back().last_error = environment_->broken;
    }
  }

  EnvironmentSensor& environment_of() {
    if (!environment_)
      throw BenchFault("the bench has no environment sensor", "environment", "read", false);
    if (!environment_->sensor)
      throw BenchFault(environment_->broken, environment_->config.name, "connect", false);
    return *environment_->sensor;
  }

  void probe_environment() {
    if (!environment_ || !environment_->sensor) return;
    EnvironmentSensor& sensor = *environment_->sensor;
    try {
      (void)sensor.read();
      set_status(sensor.name(), [&](InstrumentStatus& s) {
        s.identity = sensor.describe();
        s.connected = true;
        s.last_error.clear();
      });
    } catch (const std::exception& e) {
      set_status(sensor.name(), [&](InstrumentStatus& s) {
        s.connected = false;
        s.last_error = e.what();
      });
    }
  }

  struct StageSlot {
    StageConfig config;
    std::unique_ptr<ModbusStage> stage;
    std::string broken;  // why there is no driver
  };
  struct MeterSlot {
    instruments::MeterConfig config;
    std::unique_ptr<Meter34401A> meter;
    std::string broken;
    std::optional<Meter34401AConfig> wanted;  // the last configure_meters(): recover restores it
  };

  StageSlot& stage_slot(const std::string& name) {
    const auto it = stages_.find(name);
    if (it == stages_.end())
      throw BenchFault("no stage \"" + name + "\" on the bench", name, "connect", false);
    return it->second;
  }
  ModbusStage& stage_of(StageSlot& slot) {
    if (!slot.stage) throw BenchFault(slot.broken, slot.config.name, "connect", false);
    return *slot.stage;
  }
  Meter34401A& meter_of(MeterSlot& slot) {
    if (!slot.meter) throw BenchFault(slot.broken, slot.config.name, "connect", false);
    return *slot.meter;
  }

  void open_meter(MeterSlot& slot) {
    Meter34401A& meter = meter_of(slot);
    guarded(meter.name(), "*IDN?", [&] { meter.open(); });
    set_status(meter.name(), [&](InstrumentStatus& s) { s.identity = meter.identity(); });
  }

  // Open (if an earlier error closed it) and configured as last asked.
  void ready_meter(MeterSlot& slot) {
    Meter34401A& meter = meter_of(slot);
    if (!meter.is_open()) open_meter(slot);
    if (slot.wanted && !(meter.config() && *meter.config() == *slot.wanted))
      guarded(meter.name(), "CONF:VOLT:DC", [&] { meter.configure(*slot.wanted); });
  }

  template <class F>
  void set_status(const std::string& name, F&& change) {
    std::lock_guard lock(status_mutex_);
    for (InstrumentStatus& s : status_)
      if (s.name == name) change(s);
  }

  void succeeded(const std::string& name) {
    std::lock_guard lock(status_mutex_);
    first_error_.erase(name);
    for (InstrumentStatus& s : status_)
      if (s.name == name) {
        s.last_error.clear();
        s.connected = true;
      }
  }

  // Every fault names the instrument, the command and, when an earlier error of the same
  // episode (since the instrument's last success) came first, that one too: after a persistent
  // fault the reconnect's "connection refused" must not hide the timeout that started it.
  [[noreturn]] void fail(const std::string& name, const std::string& command,
                         const std::string& error, bool retryable, bool link) {
    std::string message = error;
    if (message.find(name) == std::string::npos || message.find(command) == std::string::npos)
      message = name + ": " + command + ": " + message;
    {
      std::lock_guard lock(status_mutex_);
      auto [first, fresh] = first_error_.try_emplace(name, message);
      if (!fresh && first->second != message) message += "; first error: " + first->second;
      for (InstrumentStatus& s : status_)
        if (s.name == name) {
          s.last_error = message;
          if (link) s.connected = false;
        }
    }
    throw BenchFault(message, name, command, retryable);
  }

  // Runs an instrument call; its errors become BenchFaults (see fail()).
  template <class F>
  auto guarded(const std::string& name, const std::string& command, F&& call) -> decltype(call()) {
    try {
      if constexpr (std::is_void_v<decltype(call())>) {
        call();
        succeeded(name);
      } else {
        auto r = call();
        succeeded(name);
        return r;
      }
    } catch (const StageAbortedError& e) {
      throw BenchAborted(e.what());
    } catch (const BenchFault&) {
      throw;
    } catch (const InstrumentError& e) {
      fail(name, e.command().empty() ? command : e.command(), e.what(), transient(e),
           link_trouble(e));
    } catch (const std::exception& e) {
      fail(name, command, e.what(), false, false);
    }
  }

  std::shared_ptr<WireLog> log_;
  ModbusLinkPool links_;
  std::map<std::string, StageSlot> stages_;
  std::map<std::pair<calibration::Axis, bool>, MeterSlot> meters_;  // (channel, reference)
  std::optional<EnvironmentSlot> environment_;
  std::mutex io_mutex_;  // the engine's calls against probe()
  mutable std::mutex status_mutex_;
  std::vector<InstrumentStatus> status_;
  std::map<std::string, std::string> first_error_;  // per instrument, since its last success
};

}  // namespace

Meter34401AConfig meter_config_of(const sequences::MeterSettings& settings, int samples) {
  Meter34401AConfig c;
  c.range_v = settings.range_v;
  c.resolution_v = settings.resolution_v;
  c.nplc = settings.nplc;
  c.autozero = settings.autozero == sequences::Autozero::off    ? AutoZero::off
               : settings.autozero == sequences::Autozero::once ? AutoZero::once
                                                                : AutoZero::on;
  c.trigger_delay_s = settings.trigger_delay_s;
  c.sample_count = std::size_t(samples);
  return c;
}

std::unique_ptr<BenchIo> make_hardware_bench(const BenchConfig& bench,
                                             std::shared_ptr<WireLog> wire_log) {
  return std::make_unique<HardwareBench>(bench, std::move(wire_log));
}

}  // namespace calbench::daemon
