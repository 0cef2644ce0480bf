// What recording a run into the record store costs the engine: the real engine (Campaign) with
// every sink a daemon's run has (record_run), on a bench whose instruments answer at once
// (tests/daemon/fake_bench_io.hpp: time scale 0, nothing but calbenchd's own work between two
// positions), once without the store and once with the daemon's RunStoreWriter (SQLite in WAL
// mode in the run's data directory, and a private PostgreSQL 15 with fsync on), alternated in
// one sitting (A B C, B C A, C A B, ...). Printed per variant: the time between two journaled
// readings (median, p90, over every position of every repeat), the run's wall time per
// position, and the runs the store recorded; beside them the machine's load average and the
// disk's fdatasync latency (median, p90), sampled every 20 ms in the data directory during the
// runs.
//   bench_store_sink [--repeat N] [--sequence FILE]   (defaults: 6, sequences/paper-3axis.json)
#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <chrono>
#include <cstdio>
#include <cstring>
#include <fstream>
#include <thread>

#include "calbench/base/files.hpp"
#include "calbench/base/time_text.hpp"
#include "calbench/instruments/bench_config.hpp"
#include "calbench/records/run_info.hpp"
#include "calbench/sequences/sequence.hpp"
#include "calbench/store/record_store.hpp"
#include "engine/campaign.hpp"
#include "engine/event_bus.hpp"
#include "engine/plan.hpp"
#include "fake_bench_io.hpp"
#include "postgres_cluster.hpp"
#include "run/run_recording.hpp"
#include "run/store_sink.hpp"

namespace {

namespace fs = std::filesystem;
using namespace calbench;
using nlohmann::json;
using Clock = std::chrono::steady_clock;

double quantile(std::vector<double> v, double q) {
  if (v.empty()) return 0;
  std::sort(v.begin(), v.end());
  return v[std::size_t(q * double(v.size() - 1) + 0.5)];
}

std::string load_average() {
  std::ifstream in("/proc/loadavg");
  std::string one, five, fifteen;
  in >> one >> five >> fifteen;
  return one + " " + five + " " + fifteen;
}

// fdatasync of a small append every 20 ms in `directory`, on its own thread, until stop().
class SyncSampler {
 public:
  explicit SyncSampler(const fs::path& directory) : file_(directory / "fdatasync-sample") {
    thread_ = std::thread([this] {
      const int fd = ::open(file_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
      if (fd < 0) return;
      while (!stopping_) {
        if (::write(fd, "0123456789abcdef\n", 17) != 17) break;
        const auto start = Clock::now();
        if (::fdatasync(fd) != 0) break;
        ms_.push_back(std::chrono::duration<double, std::milli>(Clock::now() - start).count());
        std::this_thread::sleep_for(std::chrono::milliseconds(20));
      }
      ::close(fd);
    });
  }
  std::pair<double, double> stop() {
    stopping_ = true;
    if (thread_.joinable()) thread_.join();
    std::error_code ignored;
    fs::remove(file_, ignored);
    return {quantile(ms_, 0.5), quantile(ms_, 0.9)};
  }
  ~SyncSampler() { stop(); }

 private:
  fs::path file_;
  std::atomic<bool> stopping_{false};
  std::vector<double> ms_;
  std::thread thread_;
};

struct Variant {
  std::string name;
  std::shared_ptr<daemon::RunStoreWriter> writer;  // null: no store sink
  std::vector<double> between_readings_ms;
  std::vector<double> run_medians_ms;  // each run's median time between readings
  std::vector<double> wall_per_position_ms;
  std::size_t runs = 0;
};

// The time_s of every reading of a journal, in journal order.
std::vector<double> reading_times_s(const fs::path& journal) {
  std::vector<double> times;
  std::ifstream in(journal);
  for (std::string line; std::getline(in, line);) {
    if (line.find("\"type\":\"reading\"") == std::string::npos) continue;
    const json record = json::parse(line);
    times.push_back(record.at("time_s").get<double>());
  }
  return times;
}

// One run of `sequence_text` on `io` in `dir` (a new run directory), recorded through the
// variant's sinks; the store's writer (if any) has recorded it when this returns.
void run_once(Variant& variant, const std::string& id, const fs::path& dir,
              const std::string& sequence_text, const instruments::BenchConfig& bench,
              const std::string& bench_text, test::FakeBenchIo& io, daemon::EventBus& events) {
  fs::create_directories(dir);
  sequences::Sequence sequence = sequences::parse_sequence(sequence_text, "sequence", bench);
  daemon::Plan plan = daemon::make_plan(sequence, bench);
  const std::size_t positions = plan.positions.size();
  records::RunInfo info;
  info.id = id;
  info.sequence = json::parse(sequence_text);
  info.sequence_text = sequence_text;
  info.bench = json::parse(bench_text);
  info.software_version = "bench";
  info.state = "created";
  info.total_positions = positions;
  info.started = base::iso_utc(std::chrono::system_clock::now());
  records::write_run_info(dir / "run.json", info);
  daemon::RunRecording recording =
      daemon::record_run(id, dir, sequence, plan, bench, events, false, nullptr, variant.writer);
  daemon::Campaign campaign(id, std::move(sequence), std::move(plan), bench, io,
                            std::move(recording), daemon::CampaignOptions{3, "bench"}, false);
  const auto start = Clock::now();
  campaign.start();
  campaign.join();
  const double wall_ms = std::chrono::duration<double, std::milli>(Clock::now() - start).count();
  if (variant.writer && !variant.writer->wait_caught_up(std::chrono::seconds(60)))
    throw std::runtime_error(variant.name + ": the store did not catch up with run " + id);
  const std::vector<double> times = reading_times_s(dir / "journal.jsonl");
  if (times.size() != positions)
    throw std::runtime_error(variant.name + ": run " + id + " journaled " +
                             std::to_string(times.size()) + " of " + std::to_string(positions) +
                             " readings");
  std::vector<double> intervals_ms;
  for (std::size_t i = 1; i < times.size(); ++i)
    intervals_ms.push_back((times[i] - times[i - 1]) * 1e3);
  variant.run_medians_ms.push_back(quantile(intervals_ms, 0.5));
  variant.between_readings_ms.insert(variant.between_readings_ms.end(), intervals_ms.begin(),
                                     intervals_ms.end());
  variant.wall_per_position_ms.push_back(wall_ms / double(positions));
  ++variant.runs;
}

std::shared_ptr<daemon::RunStoreWriter> writer_for(const std::string& location) {
  return std::make_shared<daemon::RunStoreWriter>(
      location, [location] { return store::open_record_store(location); }, "bench-store-sink",
      [](daemon::LogLevel level, const std::string& line) {
        if (level != daemon::LogLevel::info)
          std::fprintf(stderr, "store writer: %s\n", line.c_str());
      });
}

}  // namespace

int main(int argc, char** argv) {
  int repeats = 6;
  fs::path sequence_path = fs::path(CALBENCH_SOURCE_DIR) / "sequences" / "paper-3axis.json";
  for (int i = 1; i + 1 < argc; i += 2) {
    if (std::strcmp(argv[i], "--repeat") == 0) repeats = std::max(1, std::atoi(argv[i + 1]));
    if (std::strcmp(argv[i], "--sequence") == 0) sequence_path = argv[i + 1];
  }
  try {
    std::string pattern = (fs::temp_directory_path() / "calbench-bench-store-sink-XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    const fs::path directory = pattern;
    const std::string bench_text =
        base::read_file(fs::path(CALBENCH_SOURCE_DIR) / "config" / "sim-bench.json").value();
    const instruments::BenchConfig bench =
        instruments::parse_bench_config(bench_text, "sim-bench.json");
    const std::string sequence_text = base::read_file(sequence_path).value();

    calbench::test_support::PostgresCluster cluster({.durable = true});
    cluster.start();
    std::vector<Variant> variants(3);
    variants[0].name = "without the store";
    variants[1].name = "with the store: SQLite";
    variants[1].writer = writer_for("sqlite:" + (directory / "records.sqlite").string());
    variants[2].name = "with the store: PostgreSQL 15";
    variants[2].writer = writer_for("postgresql:" + cluster.create_database("bench_store_sink"));

    test::FakeBenchIo io(bench);
    daemon::EventBus events;
    const std::string load_before = load_average();
    SyncSampler sampler(directory);
    int number = 0;
    // One warm-up run (the page cache, the first calibration's allocations), not counted.
    {
      Variant warm_up{"warm-up", nullptr, {}, {}, {}, 0};
      run_once(warm_up, "warm-up", directory / "runs" / "warm-up", sequence_text, bench, bench_text,
               io, events);
    }
    for (int r = 0; r < repeats; ++r) {
      for (std::size_t k = 0; k < variants.size(); ++k) {
        Variant& v = variants[(k + std::size_t(r)) % variants.size()];
        const std::string id = "run-" + std::to_string(number++);
        run_once(v, id, directory / "runs" / id, sequence_text, bench, bench_text, io, events);
      }
    }
    const auto [sync_median_ms, sync_p90_ms] = sampler.stop();

    std::printf("%s, %d repeats of each variant, alternated (instruments answering at once)\n",
                sequence_path.filename().c_str(), repeats);
    for (const Variant& v : variants) {
      std::size_t recorded = 0;
      if (v.writer) recorded = v.writer->counts().recorded;
      std::printf(
          "  %-30s between readings: median %.3f ms, p90 %.3f ms (%zu intervals; the runs' "
          "medians %.3f-%.3f ms); wall per position: median %.3f ms; runs %zu",
          v.name.c_str(), quantile(v.between_readings_ms, 0.5),
          quantile(v.between_readings_ms, 0.9), v.between_readings_ms.size(),
          quantile(v.run_medians_ms, 0), quantile(v.run_medians_ms, 1),
          quantile(v.wall_per_position_ms, 0.5), v.runs);
      if (v.writer) std::printf(", store records made %zu", recorded);
      std::printf("\n");
    }
    std::printf(
        "load average before / after: %s / %s; fdatasync in %s meanwhile: median %.2f ms, p90 "
        "%.2f ms\n",
        load_before.c_str(), load_average().c_str(), directory.c_str(), sync_median_ms,
        sync_p90_ms);
    variants.clear();  // the writers drain and stop before the cluster does
    fs::remove_all(directory);
  } catch (const std::exception& error) {
    std::fprintf(stderr, "bench_store_sink: %s\n", error.what());
    return 1;
  }
  return 0;
}
