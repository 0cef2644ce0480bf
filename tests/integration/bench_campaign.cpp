// The paper's campaign at a realistic pace: calbench-sim at --time-scale 0.1 (the default;
// `bench_campaign SCALE [SEQUENCE]`), the wall time from submit to end beside the physical
// limit of the same plan on the same bench (daemon/engine/plan.hpp physical_limit: the stages'
// trapezoid profiles and in-position windows, one settle per move, the slowest meter's
// integration with every meter integrating at once). Their ratio is what the engine, the
// drivers and the protocols cost on top of physics; the daemon's wire log (microsecond
// timestamps of every exchange) says where that goes. CALBENCH_BENCH_KEEP=DIR keeps the run's
// files and logs in DIR/campaign. CALBENCH_BENCH_NICE=N runs the simulator and the daemon at
// nice N: the packaged unit's -5 (config/calbenchd.service) measures the daemon at its deployed
// priority, with the simulated instruments, which on a real bench take none of its CPU, beside
// it. Below 0 it needs root (or a raised RLIMIT_NICE); as root the daemon may also set any
// nice value, where the unit's LimitNICE and syscall filter bound it.
#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <cstdlib>
#include <cstring>
#include <ctime>
#include <fstream>
#include <map>
#include <optional>
#include <set>
#include <string>

#include <sys/resource.h>

#include "bench_processes.hpp"
#include "calbench/instruments/bench_config.hpp"
#include "calbench/sequences/sequence.hpp"
#include "engine/plan.hpp"

namespace {

using namespace calbench;
namespace fs = std::filesystem;

// "2026-12-15T13:16:22.550390Z" as seconds since the epoch.
std::optional<double> utc_s(const std::string& text) {
  std::tm tm{};
  double sec = 0;
  if (std::sscanf(text.c_str(), "%d-%d-%dT%d:%d:%lfZ", &tm.tm_year, &tm.tm_mon, &tm.tm_mday,
                  &tm.tm_hour, &tm.tm_min, &sec) != 6)
    return std::nullopt;
  tm.tm_year -= 1900;
  tm.tm_mon -= 1;
  return static_cast<double>(timegm(&tm)) + sec;
}

struct Figure {
  std::vector<double> ms;
  void add(double seconds) { ms.push_back(seconds * 1000.0); }
  void print(const char* what) const {
    if (ms.empty()) return;
    std::vector<double> v = ms;
    std::sort(v.begin(), v.end());
    double sum = 0;
    for (double x : v) sum += x;
    std::printf("    %-44s %4zu x  median %6.2f ms  p90 %6.2f ms  sum %6.3f s\n", what, v.size(),
                v[v.size() / 2], v[v.size() * 9 / 10], sum / 1000.0);
  }
};

// Where the wall time goes beyond the physical limit, from the daemon's wire log: each move's
// commands (request to the command's reply), each move beyond its profile and in-position
// window (the command's reply to "at"), each settle beyond its wait ("at" to READ?), each READ?
// beyond the integration (the first READ? to the last reply), the engine between a position's
// last reply and the next move.
void attribute(const fs::path& wire_log, const instruments::BenchConfig& config,
               const sequences::Sequence& sequence, double scale, double submitted_s,
               double ended_s) {
  std::ifstream in(wire_log);
  if (!in) return;
  std::set<std::string> meters, stages;
  for (const auto& m : config.meters) meters.insert(m.name);
  for (const auto& s : config.stages) stages.insert(s.name);
  const sequences::MeterSettings& ms = sequence.meter;
  const double sample_s =
      ms.trigger_delay_s.value_or(ms.nplc >= 1 ? 0.0015 : 0.001) +
      ms.nplc / config.mains_frequency_hz * (ms.autozero == sequences::Autozero::on ? 2.0 : 1.0);
  struct Move {
    double requested = 0;
    double target_deg = 0;
    std::optional<double> from_deg, commanded, acked;
  };
  std::map<std::string, Move> moving;
  Figure commands, motion, settle, reading, engine;
  std::optional<double> first_move, last_reply, last_at, read_start, pending_engine;
  std::size_t replies_due = 0;
  int samples = 0;
  std::string line;
  while (std::getline(in, line)) {
    // TIMESTAMP INSTRUMENT DIRECTION TEXT
    const auto a = line.find(' '), b = line.find(' ', a + 1), c = line.find(' ', b + 1);
    if (c == std::string::npos) continue;
    const std::optional<double> t = utc_s(line.substr(0, a));
    if (!t) continue;
    const std::string who = line.substr(a + 1, b - a - 1), dir = line.substr(b + 1, c - b - 1);
    const std::string text = line.substr(c + 1);
    if (stages.count(who)) {
      if (dir == "!" && text.rfind("move to ", 0) == 0) {
        moving[who] = Move{*t, std::atof(text.c_str() + 8), {}, {}, {}};
        if (!first_move) first_move = t;
        if (pending_engine) {
          engine.add(*t - *pending_engine);
          pending_engine.reset();
        }
      }
      const auto m = moving.find(who);
      if (m == moving.end()) continue;
      Move& mv = m->second;
      if (dir == "<" && !mv.from_deg && text.find("= position ") != std::string::npos) {
        mv.from_deg = std::atof(text.c_str() + text.find("= position ") + 11);
      } else if (dir == "!" && text == "command move") {
        mv.commanded = t;
      } else if (dir == "<" && mv.commanded && !mv.acked &&
                 text.find("FC16 ok") != std::string::npos) {
        mv.acked = t;
        commands.add(*t - mv.requested);
      } else if (dir == "!" && text.rfind("at ", 0) == 0 && mv.acked && mv.from_deg) {
        const instruments::StageConfig* s = config.find_stage(who);
        const double v = sequence.motion.speed_deg_per_s.value_or(s->speed_deg_per_s);
        const double acc =
            sequence.motion.acceleration_deg_per_s2.value_or(s->acceleration_deg_per_s2);
        const double window_s =
            config.simulation ? config.simulation->stage_options(who).in_position_settle_s : 0.0;
        const double expected_s =
            (daemon::motion_time_s(mv.target_deg - *mv.from_deg, v, acc) + window_s) * scale;
        motion.add(*t - *mv.acked - expected_s);
        last_at = t;
        moving.erase(m);
      }
    } else if (meters.count(who)) {
      if (dir == ">" && text == "READ?") {
        if (!read_start) {
          read_start = t;
          if (last_at) {
            double settle_s = 0;
            for (const auto& s : config.stages)
              settle_s = std::max(settle_s, sequence.motion.settle_s.value_or(s.settle_s));
            settle.add(*t - *last_at - settle_s * scale);
            last_at.reset();
          }
          samples = 0;
        }
        ++replies_due;
      } else if (dir == "<" && read_start && replies_due > 0 && !text.empty() &&
                 (text[0] == '+' || text[0] == '-')) {
        samples = std::max<int>(samples, 1 + int(std::count(text.begin(), text.end(), ',')));
        if (--replies_due == 0) {
          reading.add(*t - *read_start - samples * sample_s * scale);
          last_reply = pending_engine = t;
          read_start.reset();
        }
      }
    }
  }
  std::printf("  where the rest goes (daemon's wire.log, per occurrence):\n");
  commands.print("move commands (request to the command's reply)");
  motion.print("moves beyond profile + in-position window");
  settle.print("settles beyond the settle time");
  reading.print("READ? beyond the integration (to last reply)");
  engine.print("engine: a position's last reply to next move");
  if (first_move)
    std::printf("    %-44s %.3f s\n", "submit to the first move (open, home)",
                *first_move - submitted_s);
  if (last_reply)
    std::printf("    %-44s %.3f s\n", "last reply to the end (park, results)",
                ended_s - *last_reply);
}

}  // namespace

int main(int argc, char** argv) {
  using namespace calbench::testing;
  const double scale = argc > 1 ? std::atof(argv[1]) : 0.1;
  const fs::path sequence_file =
      argc > 2 ? fs::path(argv[2]) : source_dir / "sequences" / "paper-3axis.json";
  if (!(scale > 0)) {
    std::fprintf(stderr, "usage: bench_campaign [TIME_SCALE > 0] [SEQUENCE.json]\n");
    return 2;
  }
  int nice_value = 0;
  if (const char* wanted = std::getenv("CALBENCH_BENCH_NICE")) {
    char* end = nullptr;
    const long n = std::strtol(wanted, &end, 10);
    if (end == wanted || *end != '\0' || n < -20 || n > 19) {
      std::fprintf(stderr,
                   "bench_campaign: CALBENCH_BENCH_NICE=%s is not a nice value (-20 to 19)\n",
                   wanted);
      return 2;
    }
    // This thread's, which the simulator's and the daemon's processes inherit.
    if (::setpriority(PRIO_PROCESS, 0, int(n)) != 0) {
      std::fprintf(stderr, "bench_campaign: cannot run at nice %ld (%s)\n", n,
                   std::strerror(errno));
      return 2;
    }
    nice_value = int(n);
  }
  BenchProcesses bench("bench-campaign", scale);
  // The bench as calbenchd has it (the simulator's ready file: its ports and time scale).
  const instruments::BenchConfig config =
      instruments::load_bench_config(bench.dir() / "sim-ready.json");
  const sequences::Sequence sequence = sequences::load_sequence(sequence_file, config);
  const daemon::Plan plan = daemon::make_plan(sequence, config);
  const daemon::PlanTime limit = daemon::physical_limit(plan, sequence, config);

  const auto utc_now_s = [] {
    return std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch())
        .count();
  };
  const double submitted_s = utc_now_s();  // the wire log's clock
  const auto t0 = std::chrono::steady_clock::now();
  SyncProbe probe(bench.data_dir());
  const std::string id = bench.submit(sequence_file);
  const std::string state = bench.wait_for_end(id);
  // The end as the client saw it, before the probe's thread is stopped (it may be in its 20 ms
  // pause between samples).
  const double wall_s =
      std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  const double ended_s = utc_now_s();
  const SyncLatency sync = probe.stop();
  double load[3] = {0, 0, 0};
  if (getloadavg(load, 3) < 0) load[0] = load[1] = load[2] = 0;

  std::printf("%s at time scale %g: run %s %s, %zu positions (load average %.2f %.2f %.2f)%s\n",
              sequence_file.filename().c_str(), scale, id.c_str(), state.c_str(),
              plan.positions.size(), load[0], load[1], load[2],
              nice_value != 0
                  ? (", simulator and daemon at nice " + std::to_string(nice_value)).c_str()
                  : "");
  std::printf("  wall time       %8.2f s   (submit to end; %.1f s at time scale 1)\n", wall_s,
              wall_s / scale);
  std::printf("  physical limit  %8.2f s   (%.1f s at time scale 1)\n", limit.total_s,
              limit.total_s / scale);
  std::printf(
      "    motion        %8.2f s   (%zu legs, %zu of them approach legs; %.0f deg "
      "travelled)\n",
      limit.motion_s, limit.legs, limit.approach_legs, limit.travel_deg);
  std::printf("    settle        %8.2f s\n", limit.settle_s);
  std::printf("    integration   %8.2f s\n", limit.integration_s);
  std::printf("  ratio           %8.4f   (wall time / physical limit)\n", wall_s / limit.total_s);
  std::printf(
      "  fdatasync       %8.3f ms median, %.3f ms p90 (sampled every 20 ms during the run "
      "beside its directory)\n",
      sync.median_ms, sync.p90_ms);
  attribute(bench.data_dir() / "wire.log", config, sequence, scale, submitted_s, ended_s);
  {
    // The journal's last record (the end) to the client's seeing the run's terminal state.
    std::ifstream journal(bench.run_dir(id) / "journal.jsonl");
    std::string line, last;
    while (std::getline(journal, line))
      if (!line.empty()) last = line;
    const auto end_record = nlohmann::json::parse(last, nullptr, false);
    if (end_record.is_object() && end_record.contains("time"))
      if (const std::optional<double> t = utc_s(end_record["time"].get<std::string>()))
        std::printf("    %-44s %.3f s\n", "the end record to the client's end", ended_s - *t);
  }
  // The machine's own part: exchanges in series with an instrument that was quiet, two a move
  // leg (its command, the status read at its end) and one a position (READ? to its reply),
  // whatever the daemon does around them.
  const WakeLatency wake = measure_wake_latency();
  const std::size_t exchanges = 2 * limit.legs + plan.positions.size();
  const double exchanges_s = double(exchanges) * wake.round_trip.median_ms / 1000.0;
  std::printf(
      "  this machine (after the run): a loopback round trip after 50 ms of silence %.3f ms "
      "median, %.3f ms p90; a 50 ms sleep ends %.3f ms late (median), %.3f ms p90\n",
      wake.round_trip.median_ms, wake.round_trip.p90_ms, wake.sleep_late.median_ms,
      wake.sleep_late.p90_ms);
  std::printf(
      "    the exchanges in series (2 a move leg, 1 a position): %zu x %.3f ms = %.3f s, ratio "
      "%.4f with nothing else\n",
      exchanges, wake.round_trip.median_ms, exchanges_s,
      (limit.total_s + exchanges_s) / limit.total_s);
  // CALBENCH_BENCH_KEEP=DIR keeps the run's directory, the wire log and the daemon's log
  // (DIR/campaign): the journal's timestamps say what the run's end took.
  if (const char* keep = std::getenv("CALBENCH_BENCH_KEEP")) {
    const fs::path to = fs::path(keep) / "campaign";
    fs::remove_all(to);
    fs::create_directories(to.parent_path());
    fs::copy(bench.run_dir(id), to, fs::copy_options::recursive);
    for (const fs::path& log : {bench.data_dir() / "wire.log", bench.dir() / "daemon.log"})
      if (fs::exists(log)) fs::copy_file(log, to / log.filename());
  }
  return state == "completed" ? 0 : 1;
}
