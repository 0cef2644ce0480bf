// The readings.csv sink (daemon/run/readings_csv_sink.*): rows appended off the engine's thread
// in batches, a failed append kept and the rows after it not written, a bounded queue; and the
// sweep calibrator's thread, which runs in the background (nice 10, or SCHED_BATCH) so that its
// Monte Carlo yields to the engine and the instruments' replies, until the run waits for it.
#include <fcntl.h>
#include <gtest/gtest.h>
#include <sched.h>
#include <sys/resource.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cerrno>
#include <chrono>
#include <cmath>
#include <filesystem>
#include <fstream>
#include <future>
#include <sstream>
#include <thread>

#include "engine/run_files.hpp"
#include "fake_bench.hpp"
#include "run/readings_csv_sink.hpp"
#include "run/run_recorder.hpp"
#include "run/sweep_calibrator.hpp"

namespace calbench::daemon {
namespace {

namespace fs = std::filesystem;
using namespace std::chrono_literals;

std::string first_line(const fs::path& p) {
  std::ifstream in(p);
  std::string line;
  std::getline(in, line);
  return line;
}

// The scheduling of this process's thread named `name` (proc(5): fields 19, the nice value,
// and 41, the policy, of stat), waiting (bounded) for the thread to start and set it; policy -1
// when there is none.
Scheduling scheduling_of_thread(const std::string& name, Scheduling wanted) {
  Scheduling found{-1, 0};
  for (int k = 0; k < 200; ++k) {
    for (const auto& task : fs::directory_iterator("/proc/self/task")) {
      if (first_line(task.path() / "comm") != name) continue;
      const std::string stat = first_line(task.path() / "stat");
      std::istringstream rest(stat.substr(stat.rfind(')') + 2));  // from field 3, the state
      std::string field;
      for (int f = 3; f <= 41 && rest >> field; ++f) {
        if (f == 19) found.nice = std::stoi(field);
        if (f == 41) found.policy = std::stoi(field);
      }
    }
    if (found == wanted) return found;
    std::this_thread::sleep_for(10ms);
  }
  return found;
}

std::string shown(Scheduling s) {
  return "policy " + std::to_string(s.policy) + ", nice " + std::to_string(s.nice);
}

// This process's own scheduling: SCHED_OTHER at the nice value the tests were started with.
Scheduling usual_here() {
  errno = 0;
  const int nice = ::getpriority(PRIO_PROCESS, 0);
  return {SCHED_OTHER, errno == 0 ? nice : 0};
}

// Ten steps nicer than usual where this process may come back (root, CAP_SYS_NICE or
// RLIMIT_NICE), else SCHED_BATCH at the usual nice, which any thread may leave: what the
// calibration thread's background work uses.
Scheduling background_here() {
  const Scheduling usual = usual_here();
  const auto reversible = [&](Scheduling tried) {
    bool left_again = false;
    std::thread probe([&] {
      const sched_param none{};
      const pid_t self = ::gettid();
      left_again = ::sched_setscheduler(0, tried.policy, &none) == 0 &&
                   ::setpriority(PRIO_PROCESS, id_t(self), tried.nice) == 0 &&
                   ::sched_setscheduler(0, SCHED_OTHER, &none) == 0 &&
                   ::setpriority(PRIO_PROCESS, id_t(self), usual.nice) == 0;
    });
    probe.join();
    return left_again;
  };
  const Scheduling nicer{SCHED_OTHER, std::min(usual.nice + 10, 19)};
  if (usual.nice < 19 && reversible(nicer)) return nicer;
  if (reversible({SCHED_BATCH, usual.nice})) return {SCHED_BATCH, usual.nice};
  return usual;
}

TEST(RunSinkThreads, TheCalibrationThreadRunsInTheBackgroundAndTheRowsThreadAsUsual) {
  const fs::path dir =
      fs::temp_directory_path() / ("calbench-sink-threads-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  {
    RunRecorder recorder(dir / "journal.jsonl", {});
    SweepCalibrator calibrator(recorder, {}, 0, calibration::CalibrationOptions{}, {}, {});
    ReadingsCsvSink rows(std::make_unique<ReadingsCsv>(dir / "readings.csv", ""),
                         dir / "journal.jsonl");
    const Scheduling background = background_here();
    EXPECT_EQ(background_scheduling(), background);
    EXPECT_EQ(usual_scheduling(), usual_here());
    EXPECT_EQ(scheduling_of_thread("calbench-calib", background), background)
        << shown(scheduling_of_thread("calbench-calib", background));
    EXPECT_EQ(scheduling_of_thread("calbench-csv", usual_here()), usual_here())
        << shown(scheduling_of_thread("calbench-csv", usual_here()));
    rows.drain();
  }
  fs::remove_all(dir);
}

using testing::slurp;

// A reading whose row tells it apart from every other: its position and time in the file.
records::Reading reading_at(std::size_t position) {
  records::Reading r;
  r.step = 1;
  r.position = position;
  r.axis = calibration::Axis::x;
  r.angle_deg = double(position % 36) * 10.0;
  r.commanded_deg.sweep_deg = *r.angle_deg + 90.0;
  r.measured_deg.sweep_deg = r.commanded_deg.sweep_deg + 0.001;
  r.channels[0] = records::ChannelSamples{"dmm-x", {8.58 + 1e-6 * double(position), 8.581}, 0};
  r.time_s = 0.5 * double(position);
  return r;
}

// What the recorder hands the sink for a reading.
JournaledRecord journaled(const records::Reading& reading) {
  return JournaledRecord{records::Record{reading, "2026-01-01T00:00:00Z"}, {}};
}

// A reading of a tumble of the x axis: 36 positions 10 deg apart per sweep, the output
// 0.02 V + 0.8 V/g cos(angle) + 1e-4 V/g^2 cos^2, two samples a few uV apart.
records::Reading tumble_reading(std::size_t position) {
  records::Reading r;
  r.step = 1 + position / 36;
  r.position = position;
  r.axis = calibration::Axis::x;
  r.angle_deg = double(position % 36) * 10.0;
  r.commanded_deg.sweep_deg = *r.angle_deg;
  r.measured_deg.sweep_deg = *r.angle_deg + 0.001;
  const double c = std::cos(*r.angle_deg * 3.14159265358979 / 180.0);
  const double v = 0.02 + 0.8 * c + 1e-4 * c * c + 3e-6 * double(position % 7);
  r.channels[0] = records::ChannelSamples{"dmm-x", {v, v + 4e-6}, 0};
  r.time_s = 0.5 * double(position);
  return r;
}

// A CPU-bound neighbour on this thread's core: the core is never idle while it spins.
class CoreHog {
 public:
  CoreHog()
      : spinner_([this] {
          while (!stop_.load(std::memory_order_relaxed)) {
          }
        }) {}
  ~CoreHog() {
    stop_ = true;
    spinner_.join();
  }

 private:
  std::atomic<bool> stop_{false};
  std::thread spinner_;
};

// The run's last sweep is asked for while an earlier sweep's calibration is still under way in
// the background, on a core a CPU-bound neighbour keeps busy: the calibration thread runs at
// the usual priority from that moment, inside the earlier sweep's calibration, so that the run's
// end does not wait for a core nothing else wants (on a loaded machine, minutes).
TEST(RunSinkThreads, TheCalibrationThreadIsRaisedTheMomentTheRunWaitsForIt) {
  const fs::path dir =
      fs::temp_directory_path() / ("calbench-sink-raise-" + std::to_string(::getpid()));
  fs::create_directories(dir);
  cpu_set_t all{}, one{};
  ASSERT_EQ(::sched_getaffinity(0, sizeof all, &all), 0);
  CPU_SET(::sched_getcpu(), &one);
  ASSERT_EQ(::sched_setaffinity(0, sizeof one, &one), 0);  // the threads below inherit it
  {
    RunRecorder recorder(dir / "journal.jsonl", {});
    SweepCalibrator calibrator(recorder, {PlannedSweep{1, 0, 35}, PlannedSweep{2, 36, 71}}, 72,
                               calibration::CalibrationOptions{}, {}, {});
    const Scheduling background = background_here();
    ASSERT_EQ(scheduling_of_thread("calbench-calib", background), background);
    {
      const CoreHog neighbour;
      for (std::size_t p = 0; p < 36; ++p) calibrator.record(journaled(tumble_reading(p)));
      for (std::size_t p = 36; p < 72; ++p) calibrator.record(journaled(tumble_reading(p)));
      EXPECT_EQ(scheduling_of_thread("calbench-calib", usual_here()), usual_here())
          << shown(scheduling_of_thread("calbench-calib", usual_here()));
    }
    RunEnding ending;
    calibrator.end(ending);
    EXPECT_TRUE(ending.calibration) << "the run's calibration of its 72 readings";
  }
  ASSERT_EQ(::sched_setaffinity(0, sizeof all, &all), 0);
  fs::remove_all(dir);
}

class ReadingsCsvRows : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("calbench-readings-sink-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

TEST_F(ReadingsCsvRows, RowsQueuedTogetherAreAppendedInTheirOrderAndDrainWaitsForThem) {
  const fs::path csv = dir_ / "readings.csv";
  std::vector<records::Reading> rows;
  for (std::size_t i = 0; i < 300; ++i) rows.push_back(reading_at(i));
  {
    ReadingsCsvSink worker(std::make_unique<ReadingsCsv>(csv, readings_csv_text({})),
                           dir_ / "journal.jsonl");
    for (const records::Reading& r : rows) worker.record(journaled(r));
    worker.drain();
    EXPECT_EQ(worker.error(), std::nullopt);
    // Drained: every row is in the file, in the order queued, before the worker is gone.
    EXPECT_EQ(slurp(csv), readings_csv_text(rows));
    worker.record(journaled(reading_at(300)));
    rows.push_back(reading_at(300));
  }
  EXPECT_EQ(slurp(csv), readings_csv_text(rows)) << "the destructor finishes the queue";
}

TEST_F(ReadingsCsvRows, AFailedAppendIsKeptAndNoRowIsWrittenAfterIt) {
  const fs::path csv = dir_ / "readings.csv";
  ReadingsCsvSink worker(std::make_unique<ReadingsCsv>(csv, readings_csv_text({})),
                         dir_ / "journal.jsonl");
  worker.record(journaled(reading_at(0)));
  worker.drain();
  const std::string before = readings_csv_text(std::vector{reading_at(0)});
  ASSERT_EQ(slurp(csv), before);

  // Each replacement in one rename: the rows thread may be opening the file at this moment.
  fs::create_symlink("/dev/full", dir_ / "full");
  fs::rename(dir_ / "full", csv);
  worker.record(journaled(reading_at(1)));
  worker.drain();
  const std::optional<std::string> error = worker.error();
  ASSERT_TRUE(error.has_value()) << "ENOSPC must be kept";
  EXPECT_NE(error->find(csv.string()), std::string::npos) << *error;
  EXPECT_NE(error->find("No space left on device"), std::string::npos) << *error;

  // The disk has room again, but the file is already behind the journal: it is rebuilt from the
  // journal at the end; the sink writes nothing more, keeps the first error, and says so.
  { std::ofstream(dir_ / "again") << before; }
  fs::rename(dir_ / "again", csv);
  EXPECT_THROW(worker.record(journaled(reading_at(2))), std::runtime_error)
      << "the run's files are broken: the run fails";
  worker.drain();
  EXPECT_EQ(slurp(csv), before);
  EXPECT_EQ(worker.error(), error);
}

// readings.csv becomes a FIFO nobody reads: the rows thread blocks in open() as on a stalled
// disk. The engine may queue max_rows_queued rows beyond the batch under way, no more.
TEST_F(ReadingsCsvRows, AStalledFileHoldsTheEngineBackOnceTheQueueIsFull) {
  const fs::path csv = dir_ / "readings.csv";
  ReadingsCsvSink worker(std::make_unique<ReadingsCsv>(csv, readings_csv_text({})),
                         dir_ / "journal.jsonl");
  ASSERT_EQ(::mkfifo((dir_ / "fifo").c_str(), 0600), 0);
  fs::rename(dir_ / "fifo", csv);
  worker.record(journaled(reading_at(0)));  // the batch under way, its open() blocked
  std::vector<records::Reading> rows{reading_at(0)};
  // Until the rows thread has taken the first row, the queue holds it: wait for that.
  for (int k = 0; k < 10000 && worker.rows_waiting() > 0; ++k) std::this_thread::sleep_for(1ms);
  ASSERT_EQ(worker.rows_waiting(), 0u);
  for (std::size_t i = 1; i <= ReadingsCsvSink::max_rows_queued; ++i) {
    worker.record(journaled(reading_at(i)));  // returns at once: the queue has room
    rows.push_back(reading_at(i));
  }
  EXPECT_EQ(worker.rows_waiting(), ReadingsCsvSink::max_rows_queued);
  auto one_more = std::async(std::launch::async, [&] {
    worker.record(journaled(reading_at(ReadingsCsvSink::max_rows_queued + 1)));
  });
  EXPECT_EQ(one_more.wait_for(300ms), std::future_status::timeout)
      << "record returned with " << ReadingsCsvSink::max_rows_queued << " rows queued";
  rows.push_back(reading_at(ReadingsCsvSink::max_rows_queued + 1));

  // A reader: each batch's open/write/close reaches it; the queue drains, record returns.
  const std::string header = readings_csv_text({});
  const std::string wanted = readings_csv_text(rows).substr(header.size());
  std::string got;
  while (got.size() < wanted.size()) {
    const int fd = ::open(csv.c_str(), O_RDONLY | O_CLOEXEC);
    ASSERT_GE(fd, 0);
    char buffer[65536];
    for (ssize_t n; (n = ::read(fd, buffer, sizeof buffer)) > 0;) got.append(buffer, size_t(n));
    ::close(fd);
  }
  EXPECT_EQ(one_more.wait_for(10s), std::future_status::ready);
  worker.drain();
  EXPECT_EQ(got, wanted) << "every row, in order, none twice";
  EXPECT_EQ(worker.error(), std::nullopt);
}

}  // namespace
}  // namespace calbench::daemon
