// The live calibration of a run: keeps every reading's row as the calibration module reads it,
// and on the reading that ends a sweep calibrates every row so far on a thread of its own. The
// result goes back to the recorder as a sweep_complete record, journaled like any other and
// handed to every sink with its calibration.
#pragma once

#include <sys/types.h>

#include <condition_variable>
#include <cstddef>
#include <deque>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <thread>
#include <utility>
#include <vector>

#include "calbench/calibration/calibrate.hpp"
#include "calbench/calibration/types.hpp"
#include "engine/budget_inputs.hpp"
#include "run_sink.hpp"

namespace calbench::daemon {

class RunRecorder;

// A sweep of the plan: the positions it measures, and the step they belong to.
struct PlannedSweep {
  std::size_t step = 0, first_position = 0, last_position = 0;
};

// The calibration of the first `row_count` rows, with the partial mark when fewer positions
// than planned were measured: the canonical text and the typed result. Empty (and `why` set)
// when no method applies yet.
RunCalibration calibrate_rows(std::span<const calibration::PackedReading> rows,
                              calibration::CalibrationOptions options, std::size_t measured,
                              std::size_t planned, std::string* why);

// A thread's scheduling: its policy (sched(7); 0 is SCHED_OTHER) and nice value.
struct Scheduling {
  int policy = 0;
  int nice = 0;
  bool operator==(const Scheduling&) const = default;
};
// The scheduling the daemon's threads start with: SCHED_OTHER at the process's nice value (0, or
// what a unit's Nice= or `nice` set), read once.
Scheduling usual_scheduling();
// How the calibration thread runs while the run does not wait for it: background work that
// the process can always bring back to the usual scheduling, since the run's end must not wait
// for a starved thread.
Scheduling background_scheduling();

class SweepCalibrator : public RunSink {
 public:
  // `rows` and `measured`: a resumed run's readings so far (rows in journal order, the
  // positions measured); `planned`: the positions of the plan.
  SweepCalibrator(RunRecorder& recorder, std::vector<PlannedSweep> sweeps, std::size_t planned,
                  calibration::CalibrationOptions options,
                  const std::vector<calibration::Reading>& rows, std::vector<bool> measured,
                  MeasuredConditions conditions = {});
  ~SweepCalibrator() override;  // finishes the calibration under way, drops the rest
  SweepCalibrator(const SweepCalibrator&) = delete;
  SweepCalibrator& operator=(const SweepCalibrator&) = delete;

  void record(const JournaledRecord& record) override;
  // Waits for every sweep asked for (each journaled), then sets the run's calibration: the last
  // sweep's when no reading came after it, else one of every row, computed here.
  void end(RunEnding& ending) override;

 private:
  struct Job {
    PlannedSweep sweep;
    // The first row_count rows of the store, shared: the store is reserved for the plan and
    // only appended to, so a calibration under way reads its rows while new ones come.
    std::shared_ptr<const std::vector<calibration::PackedReading>> rows;
    std::size_t row_count = 0, measured = 0;
    calibration::CalibrationOptions options;  // with the conditions measured until then
  };
  void add_row(const records::Reading& reading);
  void calibrate_sweeps();
  // From the moment the run waits for the calibration thread (its last sweep is asked for, or
  // the run ends), the thread runs at the usual priority, raised at once even inside a sweep's
  // calibration, and every job after that on every core. Before, it runs in the background.
  void run_waits_locked();

  RunRecorder& recorder_;
  const std::vector<PlannedSweep> sweeps_;
  const std::size_t planned_;
  const calibration::CalibrationOptions options_;
  // The environment sensor's readings so far: every calibration from now on uses them
  // (budget_inputs.hpp, apply_measured_conditions).
  MeasuredConditions conditions_;
  calibration::CalibrationOptions options_now_;
  // Read and appended by the recording thread only; the jobs share it.
  std::shared_ptr<std::vector<calibration::PackedReading>> rows_;
  std::vector<bool> measured_;
  std::size_t measured_count_ = 0;

  mutable std::mutex mutex_;
  std::condition_variable queued_, done_;
  std::deque<Job> jobs_;
  bool calibrating_ = false, stopping_ = false;
  bool run_waits_ = false;
  // The calibration thread, as sched_setscheduler names it; set by the thread as it starts.
  pid_t thread_id_ = 0;
  // The latest sweep's calibration and the rows and positions it had.
  RunCalibration last_;
  std::optional<std::pair<std::size_t, std::size_t>> last_of_;
  std::thread thread_;
};

}  // namespace calbench::daemon
