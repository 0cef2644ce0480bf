#include <map>
#include <mutex>

#include "bench_io.hpp"
#include "calbench/instruments/bench_config.hpp"
#include "calbench/instruments/errors.hpp"
#include "calbench/instruments/meter_34401a.hpp"
#include "calbench/instruments/modbus_stage.hpp"
#include "calbench/instruments/wire_log.hpp"
#include "calbench/sequences/sequence.hpp"

namespace calbench::daemon {
namespace {

using namespace calbench::instruments;

class HardwareBench final : public BenchIo {
 public:
  HardwareBench(const BenchConfig& bench, std::shared_ptr<WireLog> log) : log_(std::move(log)) {
    const double time_scale = bench.time_scale.value_or(1.0);
    for (const StageConfig& s : bench.stages) {
      StageOptions o;
      o.speed_deg_per_s = s.speed_deg_per_s;
      o.acceleration_deg_per_s2 = s.acceleration_deg_per_s2;
      o.tolerance_deg = s.tolerance_deg;
      o.min_deg = s.soft_limits_deg[0];
      o.max_deg = s.soft_limits_deg[1];
      o.settle_s = 0;  // the engine settles, interruptibly, in its settling state
      o.time_scale = time_scale;
      if (time_scale < 1.0) o.min_poll = std::chrono::milliseconds(1);
      o.link.response_timeout = std::chrono::milliseconds(long(s.response_timeout_s * 1000));
      const ModbusUri uri = parse_modbus_uri(s.endpoint);
      RegisterMapProfile profile = s.profile;
      profile.counts_per_deg = s.counts_per_deg;
      stages_.emplace(
          s.name, std::make_unique<ModbusStage>(s.name, uri, profile, o, links_.get(uri, o.link)));
      status_.push_back({s.name, "stage", s.endpoint, "", false, std::nullopt, "", ""});
    }
    for (const instruments::MeterConfig& m : bench.meters) {
      MeterOptions o;
      o.mains_hz = bench.mains_frequency_hz;
      o.time_scale = time_scale;
      o.timeouts.query = std::chrono::milliseconds(long(m.timeout_s * 1000));
      meters_.emplace(m.channel,
                      std::make_unique<Meter34401A>(m.name, parse_scpi_uri(m.endpoint), o, log_));
      status_.push_back({m.name, "meter", m.endpoint, "", false, std::nullopt,
                         std::string("u_") + char(std::tolower(calibration::name_of(m.channel))),
                         ""});
    }
  }

  void open() override {
    for (auto& [channel, meter] : meters_) {
      guarded(meter->name(), [&] { meter->open(); });
      set_status(meter->name(), [&](InstrumentStatus& s) {
        s.identity = meter->identity();
        s.connected = true;
      });
    }
    for (auto& [name, stage] : stages_) {
      const double deg = guarded(name, [&] { return stage->position_deg(); });
      set_status(name, [&](InstrumentStatus& s) {
        s.connected = true;
        s.position_deg = deg;
      });
    }
  }

  std::vector<std::pair<std::string, std::string>> identities() const override {
    std::vector<std::pair<std::string, std::string>> ids;
    for (const auto& [channel, meter] : meters_) ids.emplace_back(meter->name(), meter->identity());
    for (const auto& [name, stage] : stages_) ids.emplace_back(name, stage->describe());
    return ids;
  }

  void configure_meters(const sequences::MeterSettings& settings, int samples) override {
    Meter34401AConfig c;
    c.range_v = settings.range_v;
    c.resolution_v = settings.resolution_v;
    c.nplc = settings.nplc;
    c.autozero = settings.autozero == sequences::Autozero::off    ? AutoZero::off
                 : settings.autozero == sequences::Autozero::once ? AutoZero::once
                                                                  : AutoZero::on;
    c.trigger_delay_s = settings.trigger_delay_s;
    c.sample_count = std::size_t(samples);
    for (auto& [channel, meter] : meters_)
      if (!meter->config() || !(*meter->config() == c))
        guarded(meter->name(), [&] { meter->configure(c); });
  }

  void home(const std::string& name) override {
    ModbusStage& stage = stage_named(name);
    guarded(name, [&] { stage.home(); });
    set_status(name, [&](InstrumentStatus& s) { s.position_deg = 0.0; });
  }

  double move(const std::string& name, double target_deg) override {
    ModbusStage& stage = stage_named(name);
    const MoveResult r = guarded(name, [&] { return stage.move_to(target_deg); });
    set_status(name, [&](InstrumentStatus& s) { s.position_deg = r.position_deg; });
    return r.position_deg;
  }

  std::vector<ChannelReading> measure(const std::vector<calibration::Axis>& channels) override {
    std::vector<Meter34401A*> meters;
    for (calibration::Axis c : channels) {
      const auto it = meters_.find(c);
      if (it == meters_.end())
        throw InstrumentError(std::string("no meter reads channel u_") +
                              char(std::tolower(calibration::name_of(c))));
      meters.push_back(it->second.get());
    }
    // Start all, then fetch each: the meters of one position integrate together.
    for (Meter34401A* m : meters)
      guarded(
          m->name(), [&] { m->start_measurement(); }, true);
    std::vector<ChannelReading> readings;
    for (std::size_t i = 0; i < meters.size(); ++i) {
      const Measurement m = guarded(
          meters[i]->name(), [&] { return meters[i]->finish_measurement(); }, true);
      readings.push_back({channels[i], meters[i]->name(), m.valid_values_v(), m.overload_count()});
    }
    return readings;
  }

  void recover(const std::string& instrument) override {
    for (auto& [channel, meter] : meters_) {
      if (meter->name() != instrument) continue;
      const std::optional<Meter34401AConfig> settings = meter->config();
      meter->close();
      guarded(instrument, [&] { meter->open(); });
      if (settings) guarded(instrument, [&] { meter->configure(*settings); });
    }
  }

  void stop_all() noexcept override {
    for (auto& [name, stage] : stages_) {
      try {
        stage->stop();
      } catch (...) {
      }
    }
  }
  void request_abort() override {
    for (auto& [name, stage] : stages_) stage->request_abort();
  }
  void clear_abort() override {
    for (auto& [name, stage] : stages_) stage->clear_abort();
  }
  std::vector<InstrumentStatus> status() const override {
    std::lock_guard lock(status_mutex_);
    return status_;
  }
  void close() noexcept override {
    for (auto& [channel, meter] : meters_) meter->close();
  }

 private:
  ModbusStage& stage_named(const std::string& name) {
    const auto it = stages_.find(name);
    if (it == stages_.end()) throw InstrumentError("no stage \"" + name + "\" on the bench");
    return *it->second;
  }

  template <class F>
  void set_status(const std::string& name, F&& change) {
    std::lock_guard lock(status_mutex_);
    for (InstrumentStatus& s : status_)
      if (s.name == name) change(s);
  }

  // Runs an instrument call, remembering its error for GET /api/v1/bench.
  template <class F>
  auto guarded(const std::string& name, F&& call, bool scpi_retryable = false) -> decltype(call()) {
    try {
      if constexpr (std::is_void_v<decltype(call())>) {
        call();
        set_status(name, [](InstrumentStatus& s) { s.last_error.clear(); });
      } else {
        auto r = call();
        set_status(name, [](InstrumentStatus& s) { s.last_error.clear(); });
        return r;
      }
    } catch (const StageAbortedError& e) {
      throw BenchAborted(e.what());
    } catch (const ScpiError& e) {
      set_status(name, [&](InstrumentStatus& s) { s.last_error = e.what(); });
      throw BenchFault(e.what(), name, e.command(), scpi_retryable);
    } catch (const TransportError& e) {  // timeouts too
      set_status(name, [&](InstrumentStatus& s) { s.last_error = e.what(); });
      throw BenchFault(e.what(), name, "", true);
    } catch (const LinkError& e) {
      set_status(name, [&](InstrumentStatus& s) { s.last_error = e.what(); });
      throw BenchFault(e.what(), name, "", true);
    } catch (const StageTimeoutError& e) {
      set_status(name, [&](InstrumentStatus& s) { s.last_error = e.what(); });
      throw BenchFault(e.what(), name, "", false);
    } catch (const std::exception& e) {
      set_status(name, [&](InstrumentStatus& s) { s.last_error = e.what(); });
      throw BenchFault(e.what(), name, "", false);
    }
  }

  std::shared_ptr<WireLog> log_;
  ModbusLinkPool links_;
  std::map<std::string, std::unique_ptr<ModbusStage>> stages_;
  std::map<calibration::Axis, std::unique_ptr<Meter34401A>> meters_;
  mutable std::mutex status_mutex_;
  std::vector<InstrumentStatus> status_;
};

}  // namespace

std::unique_ptr<BenchIo> make_hardware_bench(const BenchConfig& bench,
                                             std::shared_ptr<WireLog> wire_log) {
  return std::make_unique<HardwareBench>(bench, std::move(wire_log));
}

}  // namespace calbench::daemon
