#include "calbench/simulator/simulator.hpp"

#include <unistd.h>

#include <spdlog/spdlog.h>
#include <cstdio>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

#include "calbench/base/files.hpp"
#include "calbench/instruments/bench_config.hpp"
#include "calbench/instruments/uri.hpp"
#include "calbench/jsonio/parse.hpp"
#include "calbench/simulator/endpoints.hpp"
#include "calbench/simulator/event_loop.hpp"
#include "calbench/simulator/faults.hpp"
#include "calbench/simulator/replay.hpp"
#include "calbench/simulator/sim_bench.hpp"

namespace calbench::simulator {

namespace {

std::string read_text(const std::filesystem::path& path) {
  std::optional<std::string> text = base::read_file(path);
  if (!text) throw std::runtime_error(path.string() + ": cannot open the bench config");
  return std::move(*text);
}

}  // namespace

void write_file_atomically(const std::filesystem::path& path, const std::string& text) {
  const std::filesystem::path tmp =
      path.string() + ".tmp." + std::to_string(static_cast<long>(::getpid()));
  {
    std::ofstream out(tmp, std::ios::binary | std::ios::trunc);
    if (!out) throw std::runtime_error(tmp.string() + ": cannot write");
    out << text;
    out.flush();
    if (!out) throw std::runtime_error(tmp.string() + ": write failed");
  }
  std::filesystem::rename(tmp, path);
}

struct Simulator::Impl {
  std::string config_text;
  instruments::BenchConfig config;
  SimBench bench;
  FaultEngine faults;
  EventLoop loop;
  std::optional<Replay> replay;
  std::vector<std::unique_ptr<Endpoint>> endpoints;
  std::map<std::string, Endpoint*> endpoint_of;  // instrument name -> endpoint
  Endpoint* control = nullptr;
  std::optional<std::uint64_t> seed_override;

  explicit Impl(const SimulatorOptions& o)
      : config_text(read_text(o.config_path)),
        config(instruments::parse_bench_config(config_text, o.config_path.string())),
        bench(config, o.time_scale, o.seed),
        faults(bench),
        loop([this] { return bench.now_s(); }),
        seed_override(o.seed) {
    spdlog::info("bench \"{}\" from {}: time scale {}", config.name, o.config_path.string(),
                 bench.time().scale);
    if (o.replay_run_dir) {
      double tolerance_deg = 1e9;
      for (const auto& s : config.stages) tolerance_deg = std::min(tolerance_deg, s.tolerance_deg);
      std::vector<std::string> meter_names;
      for (const auto& m : config.meters) meter_names.push_back(m.name);
      replay.emplace(*o.replay_run_dir, tolerance_deg, meter_names);
      bench.set_recorded(
          [this](const std::string& meter, const SampleRequest& r, double sweep, double index) {
            return replay->samples(meter, r.count, sweep, index);
          });
    }
    if (o.faults_file)
      for (FaultSpec& f : faults_from_file(o.faults_file->string())) faults.add(f, 0);

    // Stages sharing a link (same host and port, or the same serial line) share one server.
    std::map<std::string, std::pair<std::string, std::vector<ModbusUnit>>> links;
    for (auto& s : bench.stages()) {
      const instruments::ModbusUri u = instruments::parse_modbus_uri(s.config->endpoint);
      auto& link = links[instruments::link_key(u)];
      link.first = s.config->endpoint;
      for (const ModbusUnit& other : link.second)
        if (other.unit == u.unit)
          throw std::runtime_error("stages " + other.name() + " and " + s.config->name +
                                   " share unit " + std::to_string(u.unit) + " on " +
                                   instruments::link_key(u));
      link.second.push_back({u.unit, &s, nullptr});
    }
    // The environment sensor may share a line (or a gateway) with the stages, at its own unit.
    if (SimBench::SimEnvironment* env = bench.environment()) {
      const instruments::ModbusUri u = instruments::parse_modbus_uri(env->config->endpoint);
      auto& link = links[instruments::link_key(u)];
      if (link.first.empty()) link.first = env->config->endpoint;
      for (const ModbusUnit& other : link.second)
        if (other.unit == u.unit)
          throw std::runtime_error("stage " + other.name() + " and environment sensor " +
                                   env->config->name + " share unit " + std::to_string(u.unit) +
                                   " on " + instruments::link_key(u));
      link.second.push_back({u.unit, nullptr, env});
    }
    for (auto& [key, link] : links) {
      endpoints.push_back(make_modbus_endpoint(loop, bench, faults, link.first, link.second));
      for (const ModbusUnit& u : link.second) endpoint_of[u.name()] = endpoints.back().get();
    }
    for (auto& m : bench.meters()) {
      endpoints.push_back(make_scpi_endpoint(loop, bench, faults, m));
      endpoint_of[m.config->name] = endpoints.back().get();
    }
    if (config.simulation && config.simulation->control) {
      endpoints.push_back(make_control_endpoint(loop, bench, faults, *config.simulation->control));
      control = endpoints.back().get();
    }
  }

  std::string bound_config() const {
    nlohmann::ordered_json doc = jsonio::parse_ordered(config_text);
    for (auto& s : doc["stages"])
      s["endpoint"] = endpoint_of.at(s["name"].get<std::string>())->bound_uri(s["name"]);
    for (auto& m : doc["meters"])
      m["endpoint"] = endpoint_of.at(m["name"].get<std::string>())->bound_uri(m["name"]);
    if (doc.contains("environment") && doc["environment"].is_object()) {
      const std::string name = doc["environment"].value("name", std::string("environment"));
      doc["environment"]["endpoint"] = endpoint_of.at(name)->bound_uri(name);
    }
    if (control) doc["simulation"]["control"] = control->bound_uri("control");
    // The daemon scales its waits by the time scale the simulator really runs at.
    doc["time_scale"] = bench.time().scale;
    if (seed_override && doc.contains("simulation") && doc["simulation"].is_object())
      doc["simulation"]["seed"] = *seed_override;
    return doc.dump(2) + "\n";
  }
};

Simulator::Simulator(const SimulatorOptions& options) : impl_(std::make_unique<Impl>(options)) {
  if (options.ready_file) {
    write_file_atomically(*options.ready_file, impl_->bound_config());
    spdlog::info("ready: bound endpoints written to {}", options.ready_file->string());
  }
}

Simulator::~Simulator() = default;

std::string Simulator::bound_config_json() const { return impl_->bound_config(); }

void Simulator::run() { impl_->loop.run(); }

}  // namespace calbench::simulator
