// The paper's campaign at a realistic pace: calbench-sim at --time-scale 0.1 (the default;
// `bench_campaign SCALE [SEQUENCE]`), the wall time from submit to end beside the physical
// limit of the same plan on the same bench (daemon/engine/plan.hpp physical_limit: the stages'
// trapezoid profiles and in-position windows, one settle per move, the slowest meter's
// integration with every meter integrating at once). Their ratio is what the engine, the
// drivers and the protocols cost on top of physics.
#include <chrono>
#include <cstdio>
#include <cstdlib>

#include "bench_processes.hpp"
#include "calbench/instruments/bench_config.hpp"
#include "calbench/sequences/sequence.hpp"
#include "engine/plan.hpp"

int main(int argc, char** argv) {
  using namespace calbench;
  using namespace calbench::testing;
  const double scale = argc > 1 ? std::atof(argv[1]) : 0.1;
  const fs::path sequence_file =
      argc > 2 ? fs::path(argv[2]) : source_dir / "sequences" / "paper-3axis.json";
  if (!(scale > 0)) {
    std::fprintf(stderr, "usage: bench_campaign [TIME_SCALE > 0] [SEQUENCE.json]\n");
    return 2;
  }
  BenchProcesses bench("bench-campaign", scale);
  // The bench as calbenchd has it (the simulator's ready file: its ports and time scale).
  const instruments::BenchConfig config =
      instruments::load_bench_config(bench.dir() / "sim-ready.json");
  const sequences::Sequence sequence = sequences::load_sequence(sequence_file, config);
  const daemon::Plan plan = daemon::make_plan(sequence, config);
  const daemon::PlanTime limit = daemon::physical_limit(plan, sequence, config);

  const auto t0 = std::chrono::steady_clock::now();
  const std::string id = bench.submit(sequence_file);
  const std::string state = bench.wait_for_end(id);
  const double wall_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();

  std::printf("%s at time scale %g: run %s %s, %zu positions\n",
              sequence_file.filename().c_str(), scale, id.c_str(), state.c_str(),
              plan.positions.size());
  std::printf("  wall time       %8.2f s   (submit to end; %.1f s at time scale 1)\n", wall_s,
              wall_s / scale);
  std::printf("  physical limit  %8.2f s   (%.1f s at time scale 1)\n", limit.total_s,
              limit.total_s / scale);
  std::printf("    motion        %8.2f s   (%zu legs, %zu of them approach legs; %.0f deg "
              "travelled)\n",
              limit.motion_s, limit.legs, limit.approach_legs, limit.travel_deg);
  std::printf("    settle        %8.2f s\n", limit.settle_s);
  std::printf("    integration   %8.2f s\n", limit.integration_s);
  std::printf("  ratio           %8.4f   (wall time / physical limit)\n", wall_s / limit.total_s);
  return state == "completed" ? 0 : 1;
}
