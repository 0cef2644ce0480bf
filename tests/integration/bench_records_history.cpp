// `calbench history` of a DUT with 1,000 calibrations, end to end: the real calbench against
// the real calbenchd (and calbench-sim) on loopback, the daemon's SQLite record store loaded
// with 10,000 recorded calibrations (the DUT's 1,000 and 900 other DUTs' 10 each), each with 77
// calibrated values (what a quick-check run records) and 5 pieces of equipment. Printed: the
// load, then median and p90 of 20 calls of each layer: the store's runs_of of the DUT (every
// value of every run, for comparison), its headlines_of (the values a history shows, what the
// daemon asks for), the history's JSON from those headlines as a tree (dut_history_json, dumped),
// as the text the API answers (dut_history_text) and as its table (dut_history_table, what
// calbenchd answers to Accept: text/plain), GET /api/v1/duts/SERIAL/history over HTTP as JSON
// and as text/plain (with calbenchd's CPU time per request), the whole `calbench history SERIAL`
// process (started without a shell, its table to /dev/null) and, for what of it is starting a
// process, the whole `calbench --help`; beside them the machine's load average and the disk's
// fdatasync latency during the same calls. It fails when the text does not read back as the tree,
// or the API's table is not dut_history_table's.
//   bench_records_history            (no arguments; docs/performance.md has the figures)
#include <fcntl.h>
#include <spawn.h>
#include <sys/resource.h>
#include <sys/wait.h>
#include <time.h>
#include <unistd.h>

#include <algorithm>
#include <chrono>
#include <cstdio>
#include <fstream>
#include <functional>
#include <iterator>
#include <nlohmann/json.hpp>
#include <sstream>
#include <vector>

#include "bench_processes.hpp"
#include "connections.hpp"
#include "dut_history.hpp"
#include "sql_record_store.hpp"

namespace {

using namespace calbench::testing;
using calbench::store::CalibratedValue;
using calbench::store::StoredRun;
using Clock = std::chrono::steady_clock;

constexpr int dut_calibrations = 1000;
constexpr int other_duts = 900;
constexpr int calibrations_per_other_dut = 10;
constexpr int load_batch = 500;
constexpr int repeats = 20;
const std::string heavy_serial = "SN-BENCH-1000";

struct Spread {
  double median_ms = 0, p90_ms = 0;
  double cpu_median_ms = 0;  // CPU time per call: this process's, or its children's
};

double median_of(std::vector<double> ms) {
  std::sort(ms.begin(), ms.end());
  return ms[ms.size() / 2];
}

// CPU time so far of this process (children: of its waited-for children), in ms.
double cpu_ms(bool children) {
  if (children) {
    rusage u{};
    ::getrusage(RUSAGE_CHILDREN, &u);
    return (double(u.ru_utime.tv_sec + u.ru_stime.tv_sec) * 1e3 +
            double(u.ru_utime.tv_usec + u.ru_stime.tv_usec) / 1e3);
  }
  timespec now{};
  ::clock_gettime(CLOCK_PROCESS_CPUTIME_ID, &now);
  return double(now.tv_sec) * 1e3 + double(now.tv_nsec) / 1e6;
}

Spread timed(const std::function<void()>& call, bool children = false) {
  std::vector<double> ms, cpu;
  for (int i = 0; i < repeats; ++i) {
    const auto start = Clock::now();
    const double cpu_start = cpu_ms(children);
    call();
    ms.push_back(std::chrono::duration<double, std::milli>(Clock::now() - start).count());
    cpu.push_back(cpu_ms(children) - cpu_start);
  }
  std::vector<double> sorted = ms;
  std::sort(sorted.begin(), sorted.end());
  return {median_of(ms), sorted[std::size_t(0.9 * double(sorted.size()))], median_of(cpu)};
}

// The 77 values of a quick-check run's calibration.json as the store sink records them: per axis
// the paper's 2 and the tumble model's 12 (headline bias and scale factor with u, U and k), the
// whole sensor's matrix and norm models' 35.
std::vector<CalibratedValue> values_of(int number) {
  std::vector<CalibratedValue> values;
  const double drift = 1e-6 * number;
  for (const char* axis : {"X", "Y", "Z"}) {
    values.push_back(
        {"paper", axis, "additive_v", 8.5 + drift, std::nullopt, std::nullopt, std::nullopt});
    values.push_back({"paper", axis, "multiplicative_v_per_g", 1.6 + drift, std::nullopt,
                      std::nullopt, std::nullopt});
    values.push_back({"tumble", axis, "bias_v", 8.58 + drift, 2.5e-4, 5.1e-4, 2.04});
    values.push_back({"tumble", axis, "scale_factor_v_per_g", 1.58 + drift, 1.5e-4, 3.2e-4, 2.1});
    for (const char* q : {"bias_g", "k2_g_per_g2", "k3_g_per_g3", "misalignment_p_rad",
                          "misalignment_o_rad", "cross_coupling_ip_g_per_g2", "residual_rms_v",
                          "scale_factor_v_per_m_s2", "harmonic_a1_v", "harmonic_b1_v"})
      values.push_back({"tumble", axis, q, 1e-3 + drift, 1e-5, 2e-5, 2.0});
  }
  for (int i = 0; i < 35; ++i)
    values.push_back({i < 24 ? "matrix" : "norm", "XYZ"[i % 3] + std::string(),
                      "term_" + std::to_string(i), 0.01 * i + drift, 1e-5, std::nullopt,
                      std::nullopt});
  return values;
}

StoredRun calibration(int number, const std::string& serial, int days_before_now) {
  StoredRun run;
  run.bench_id = "simulated paper bench";
  run.run_id = "bench-run-" + std::to_string(number);
  run.dut_serial = serial;
  run.state = "completed";
  run.sequence_name = "quick-check";
  const auto when = std::chrono::system_clock::now() - std::chrono::hours(24 * days_before_now);
  const std::time_t t = std::chrono::system_clock::to_time_t(when);
  char text[40];
  std::strftime(text, sizeof text, "%Y-%m-%dT%H:%M:%S.000000Z", std::gmtime(&t));
  run.started_utc = run.ended_utc = text;
  for (const char* meter : {"dmm-x", "dmm-y", "dmm-z", "sweep", "index"})
    run.equipment.push_back({meter, "", "HEWLETT-PACKARD,34401A,0,11-5-2", "", false});
  run.values = values_of(number);
  return run;
}

void load(const std::string& location) {
  calbench::store::SqlRecordStore store(calbench::store::open_sql_connection(location));
  store.add_dut({heavy_serial, "Acme", "ACC-3", "Lab A", "Customer B", "", ""});
  for (int d = 0; d < other_duts; ++d)
    store.add_dut({"SN-OTHER-" + std::to_string(d), "Acme", "ACC-3", "", "", "", ""});
  std::vector<StoredRun> batch;
  const auto flush = [&] {
    store.record_runs(batch);
    batch.clear();
  };
  // The DUT's 1,000 calibrations a few days apart, the others' 10 each among them.
  for (int i = 0; i < dut_calibrations; ++i) {
    batch.push_back(calibration(i, heavy_serial, 3 * (dut_calibrations - i)));
    if (batch.size() == load_batch) flush();
  }
  int number = dut_calibrations;
  for (int d = 0; d < other_duts; ++d)
    for (int i = 0; i < calibrations_per_other_dut; ++i) {
      batch.push_back(calibration(number++, "SN-OTHER-" + std::to_string(d), 30 * i + d % 30));
      if (batch.size() == load_batch) flush();
    }
  if (!batch.empty()) flush();
}

// CPU time so far of process `pid` (user and system, /proc/PID/stat), in ms.
double process_cpu_ms(pid_t pid) {
  std::ifstream in("/proc/" + std::to_string(pid) + "/stat");
  std::string stat((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  // The fields after the command's name in parentheses (which may hold spaces): state is 3rd,
  // utime the 14th, stime the 15th.
  std::istringstream fields(stat.substr(stat.rfind(')') + 2));
  std::string field;
  double ticks = 0;
  for (int i = 3; i <= 15 && fields >> field; ++i)
    if (i >= 14) ticks += std::stod(field);
  return ticks * 1e3 / double(::sysconf(_SC_CLK_TCK));
}

// Runs the program with its arguments, its output and errors to /dev/null, as a shell would
// start it but without the shell; its exit status, -1 when it could not run or was killed.
int run_quietly(const std::vector<std::string>& args) {
  std::vector<char*> argv;
  for (const std::string& a : args) argv.push_back(const_cast<char*>(a.c_str()));
  argv.push_back(nullptr);
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  posix_spawn_file_actions_addopen(&actions, 2, "/dev/null", O_WRONLY, 0);
  pid_t pid = 0;
  const int spawned = posix_spawn(&pid, argv[0], &actions, nullptr, argv.data(), environ);
  posix_spawn_file_actions_destroy(&actions);
  if (spawned != 0) return -1;
  int status = 0;
  if (::waitpid(pid, &status, 0) != pid) return -1;
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

std::string load_average() {
  std::ifstream in("/proc/loadavg");
  std::string one, five, fifteen;
  in >> one >> five >> fifteen;
  return one + " " + five + " " + fifteen;
}

}  // namespace

int main() {
  BenchProcesses bench("bench-records-history", 0.0);
  const std::string location = (bench.data_dir() / "records.sqlite").string();
  const auto load_start = Clock::now();
  load(location);
  std::printf("load: %d recorded calibrations (%d of %s), 77 values each, into %s in %.1f s\n",
              dut_calibrations + other_duts * calibrations_per_other_dut, dut_calibrations,
              heavy_serial.c_str(), location.c_str(),
              std::chrono::duration<double>(Clock::now() - load_start).count());

  SyncProbe sync(bench.data_dir());
  const std::string load_before = load_average();
  const auto store = calbench::store::open_record_store(location);
  std::vector<StoredRun> runs;
  const Spread runs_of = timed([&] { runs = store->runs_of(heavy_serial); });
  std::vector<calbench::store::RunHeadlines> headlines;
  const auto wanted = calbench::daemon::headline_value_names();
  const Spread headlines_of = timed([&] { headlines = store->headlines_of(heavy_serial, wanted); });
  const auto dut = store->dut(heavy_serial);
  std::size_t json_bytes = 0;
  const Spread history_json = timed(
      [&] { json_bytes = calbench::daemon::dut_history_json(*dut, headlines).dump().size(); });
  std::string history_text;
  const Spread history_text_spread =
      timed([&] { history_text = calbench::daemon::dut_history_text(*dut, headlines); });
  const bool text_is_tree = nlohmann::json::parse(history_text).dump() ==
                            calbench::daemon::dut_history_json(*dut, headlines).dump();
  std::string history_table;
  const Spread history_table_spread =
      timed([&] { history_table = calbench::daemon::dut_history_table(*dut, headlines); });
  const auto client = bench.api();
  int status = 0;
  std::size_t http_bytes = 0;
  const double daemon_cpu_before_ms = process_cpu_ms(bench.daemon_pid());
  const Spread http = timed([&] {
    const auto r = client.get("/api/v1/duts/" + heavy_serial + "/history");
    status = r.status;
    http_bytes = r.body.size();
  });
  const double daemon_cpu_per_request_ms =
      (process_cpu_ms(bench.daemon_pid()) - daemon_cpu_before_ms) / repeats;
  int table_status = 0;
  std::size_t table_bytes = 0;
  bool daemons_table_matches = true, table_answered = false;
  const double daemon_cpu_before_table_ms = process_cpu_ms(bench.daemon_pid());
  const Spread http_table = timed([&] {
    const auto r = client.get("/api/v1/duts/" + heavy_serial + "/history", "text/plain");
    table_status = r.status;
    table_bytes = r.body.size();
    // A daemon of a version before the table answers JSON (CALBENCH_BIN_DIR of an older build).
    table_answered = r.content_type.rfind("text/plain", 0) == 0;
    daemons_table_matches = daemons_table_matches && (!table_answered || r.body == history_table);
  });
  const double daemon_cpu_per_table_ms =
      (process_cpu_ms(bench.daemon_pid()) - daemon_cpu_before_table_ms) / repeats;
  const std::string calbench = (bin_dir / "calbench").string();
  int exit_code = 0;
  const Spread cli = timed(
      [&] {
        exit_code = run_quietly({calbench, "history", heavy_serial, "--server", bench.url(),
                                 "--data-dir", bench.data_dir().string()});
      },
      true);
  int help_exit_code = 0;
  const Spread help = timed([&] { help_exit_code = run_quietly({calbench, "--help"}); }, true);
  const SyncLatency disk = sync.stop();
  if (runs.size() != dut_calibrations || headlines.size() != dut_calibrations || status != 200 ||
      table_status != 200 || exit_code != 0 || help_exit_code != 0 || !text_is_tree ||
      !daemons_table_matches) {
    std::fprintf(stderr,
                 "bench_records_history: %zu runs, HTTP %d and %d, calbench exit %d, --help exit "
                 "%d, the history's text %s its tree, the API's table %s dut_history_table's\n",
                 runs.size(), status, table_status, exit_code, help_exit_code,
                 text_is_tree ? "reads back as" : "DIFFERS FROM",
                 daemons_table_matches ? "is" : "DIFFERS FROM");
    return 1;
  }
  std::printf(
      "history of %s (%zu calibrations; its tree dumped %zu bytes, its text %zu, the API's answer"
      " %zu, its table %zu), median / p90 of %d (wall), median CPU:\n",
      heavy_serial.c_str(), runs.size(), json_bytes, history_text.size(), http_bytes, table_bytes,
      repeats);
  const auto line = [](const char* what, const Spread& s, const char* cpu_of) {
    std::printf("  %-32s %8.2f / %8.2f ms, CPU %8.2f ms (%s)\n", what, s.median_ms, s.p90_ms,
                s.cpu_median_ms, cpu_of);
  };
  line("store runs_of (SQLite)", runs_of, "in process");
  line("store headlines_of (SQLite)", headlines_of, "in process");
  line("dut_history_json (tree, dump)", history_json, "in process");
  line("dut_history_text (the API's)", history_text_spread, "in process");
  line("dut_history_table (text/plain)", history_table_spread, "in process");
  line("GET /api/v1/duts/S/history", http, "the client's");
  std::printf("  %-32s %8s   %8s     CPU %8.2f ms (calbenchd's, the mean of the %d requests)\n", "",
              "", "", daemon_cpu_per_request_ms, repeats);
  line(table_answered ? "the same, Accept: text/plain" : "Accept: text/plain (JSON answered)",
       http_table, "the client's");
  std::printf("  %-32s %8s   %8s     CPU %8.2f ms (calbenchd's, the mean of the %d requests)\n", "",
              "", "", daemon_cpu_per_table_ms, repeats);
  line("calbench history (the process)", cli, "the calbench process");
  line("calbench --help (start-up)", help, "the calbench process");
  std::printf(
      "load average before / after: %s / %s; fdatasync in the data directory: median "
      "%.2f ms, p90 %.2f ms\n",
      load_before.c_str(), load_average().c_str(), disk.median_ms, disk.p90_ms);
  return 0;
}
