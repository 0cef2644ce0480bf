// calbench-sim: the simulated bench (config/README.md, simulator/README.md).
#include <spdlog/sinks/stdout_color_sinks.h>
#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>
#include <iostream>

#include "calbench/simulator/simulator.hpp"

int main(int argc, char** argv) {
  CLI::App app{"calbench-sim: a simulated bench (Modbus stages, 34401A meters) on real protocols"};
  calbench::simulator::SimulatorOptions o;
  std::string config, replay, faults, ready, level = "info";
  double time_scale = -1;
  std::uint64_t seed = 0;
  app.add_option("--config", config, "bench config (calbench.bench/1)")->required();
  auto* ts = app.add_option("--time-scale", time_scale,
                            "1 real time, 0.01 a hundred times faster, 0 instant")
                 ->check(CLI::NonNegativeNumber);
  auto* sd = app.add_option("--seed", seed, "noise seed (overrides simulation.seed)");
  app.add_option("--replay", replay, "serve the readings of a recorded run (its directory)");
  app.add_option("--faults", faults, "faults to inject (JSON)");
  app.add_option("--ready-file", ready,
                 "written atomically once every endpoint listens: the config with the bound URIs");
  app.add_option("--log-level", level, "trace, debug, info, warn, error");
  CLI11_PARSE(app, argc, argv);

  auto logger = spdlog::stderr_color_mt("calbench-sim");
  spdlog::set_default_logger(logger);
  spdlog::set_level(spdlog::level::from_str(level));
  spdlog::flush_on(spdlog::level::info);

  o.config_path = config;
  if (*ts) o.time_scale = time_scale;
  if (*sd) o.seed = seed;
  if (!replay.empty()) o.replay_run_dir = replay;
  if (!faults.empty()) o.faults_file = faults;
  if (!ready.empty()) o.ready_file = ready;
  try {
    calbench::simulator::Simulator sim(o);
    sim.run();
    spdlog::info("stopped");
    return 0;
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
}
