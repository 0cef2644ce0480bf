#include "sweep_calibrator.hpp"

#include <malloc.h>
#include <sched.h>
#include <sys/resource.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <span>
#include <thread>

#include "calbench/calibration/reproducibility.hpp"
#include "calbench/calibration/result_json.hpp"
#include "engine/budget_inputs.hpp"
#include "run_recorder.hpp"
#include "sink_thread.hpp"

namespace calbench::daemon {

RunCalibration calibrate_rows(std::span<const calibration::PackedReading> rows,
                              calibration::CalibrationOptions options, std::size_t measured,
                              std::size_t planned, std::string* why) {
  try {
    // The positions are freed before the text is made: only the result and its text are held.
    auto result = std::make_shared<calibration::CalibrationResult>([&] {
      const auto positions = calibration::group_positions(rows);
      resolve_autorange(options.type_b, positions);
      calibration::CalibrationResult r =
          calibration::calibrate(positions, calibration::Method::all, options);
      calibration::add_reproducibility(r, rows, options);  // where the rows remount the sensor
      return r;
    }());
    if (measured < planned) result->partial = calibration::PartialRun{measured, planned};
    auto text = std::make_shared<const std::string>(calibration::to_json_text(*result));
    return {std::move(result), std::move(text)};
  } catch (const std::exception& e) {
    if (why) *why = e.what();
    return {};
  }
}

namespace {
// What the run's end waits for has every core: nothing else of the run is left to do.
std::size_t calibration_threads_at_end() {
  return std::max(1u, std::thread::hardware_concurrency());
}

// The thread's policy and nice value (sched(7); a thread's own with setpriority on its id).
bool set_scheduling(pid_t thread_id, Scheduling scheduling) {
  const sched_param no_priority{};
  return ::sched_setscheduler(thread_id, scheduling.policy, &no_priority) == 0 &&
         ::setpriority(PRIO_PROCESS, id_t(thread_id), scheduling.nice) == 0;
}

}  // namespace

Scheduling usual_scheduling() {
  static const Scheduling usual = [] {
    errno = 0;  // getpriority may return -1 as a nice value
    const int nice = ::getpriority(PRIO_PROCESS, 0);
    return Scheduling{SCHED_OTHER, errno == 0 ? nice : 0};
  }();
  return usual;
}

// Ten steps nicer than the usual (weight 110 against 1024 at nice 0: a tenth of a core beside a
// CPU-bound process at the daemon's own nice and in its group, so that a sweep's calibration
// still ends within the next sweep on a loaded machine, where SCHED_IDLE would starve it until
// the run's end and pile every sweep's calibration there) where this process may come back
// (sched(7): CAP_SYS_NICE, or RLIMIT_NICE); else SCHED_BATCH at the usual nice, which an
// unprivileged thread may always leave; else the usual (a seccomp filter refusing both, as
// @resources does; the packaged unit allows the two calls again and sets LimitNICE to its Nice).
// Tried once, on a thread of its own.
Scheduling background_scheduling() {
  static const Scheduling scheduling = [] {
    const Scheduling usual = usual_scheduling();
    const auto reversible = [&](Scheduling tried) {
      bool left_again = false;
      std::thread probe([&] { left_again = set_scheduling(0, tried) && set_scheduling(0, usual); });
      probe.join();
      return left_again;
    };
    if (usual.nice < 19 && reversible({SCHED_OTHER, std::min(usual.nice + 10, 19)}))
      return Scheduling{SCHED_OTHER, std::min(usual.nice + 10, 19)};
    if (reversible({SCHED_BATCH, usual.nice})) return Scheduling{SCHED_BATCH, usual.nice};
    return usual;
  }();
  return scheduling;
}

SweepCalibrator::SweepCalibrator(RunRecorder& recorder, std::vector<PlannedSweep> sweeps,
                                 std::size_t planned, calibration::CalibrationOptions options,
                                 const std::vector<calibration::Reading>& rows,
                                 std::vector<bool> measured, MeasuredConditions conditions)
    : recorder_(recorder),
      sweeps_(std::move(sweeps)),
      planned_(planned),
      options_(std::move(options)),
      conditions_(std::move(conditions)),
      options_now_(options_),
      rows_(std::make_shared<std::vector<calibration::PackedReading>>()),
      measured_(std::move(measured)) {
  measured_count_ = std::size_t(std::count(measured_.begin(), measured_.end(), true));
  apply_measured_conditions(options_now_.type_b, conditions_);
  rows_->reserve(std::max(planned_, rows.size()));
  for (const calibration::Reading& row : rows) rows_->emplace_back(row);
  thread_ = start_sink_thread("calbench-calib", [this] { calibrate_sweeps(); });
}

SweepCalibrator::~SweepCalibrator() {
  stop_sink_thread(thread_, mutex_, queued_, [this] {
    stopping_ = true;
    jobs_.clear();
  });
}

void SweepCalibrator::add_row(const records::Reading& reading) {
  if (rows_->size() == rows_->capacity()) {
    // More rows than planned positions (never in a plan's run): a larger store; the jobs under
    // way keep the old one alive.
    auto larger = std::make_shared<std::vector<calibration::PackedReading>>();
    larger->reserve(std::max<std::size_t>(2 * rows_->capacity(), 64));
    larger->assign(rows_->begin(), rows_->end());
    rows_ = std::move(larger);
  }
  rows_->emplace_back(records::calibration_row(reading, rows_->size() + 2));
  if (reading.position >= measured_.size()) measured_.resize(reading.position + 1, false);
  if (!measured_[reading.position]) {
    measured_[reading.position] = true;
    ++measured_count_;
  }
}

void SweepCalibrator::record(const JournaledRecord& journaled) {
  if (const auto* c = journaled.get<records::Conditions>()) {
    if (!conditions_.so_far) conditions_.so_far.emplace();
    conditions_.so_far->add(*c);
    options_now_ = options_;
    apply_measured_conditions(options_now_.type_b, conditions_);
    return;
  }
  const auto* reading = journaled.get<records::Reading>();
  if (!reading) return;
  add_row(*reading);
  bool asked = false;
  for (const PlannedSweep& sweep : sweeps_) {
    if (sweep.last_position != reading->position) continue;
    std::lock_guard lock(mutex_);
    jobs_.push_back(Job{sweep, rows_, rows_->size(), measured_count_, options_now_});
    if (measured_count_ >= planned_) run_waits_locked();
    asked = true;
  }
  if (asked) queued_.notify_one();
}

void SweepCalibrator::run_waits_locked() {
  if (run_waits_) return;
  run_waits_ = true;
  if (thread_id_ != 0 && background_scheduling() != usual_scheduling())
    set_scheduling(thread_id_, usual_scheduling());
}

void SweepCalibrator::end(RunEnding& ending) {
  {
    std::unique_lock lock(mutex_);
    run_waits_locked();
    const auto finished = [&] { return jobs_.empty() && !calibrating_; };
    if (ending.beat) {
      const auto interval =
          std::chrono::duration<double>(std::clamp(ending.beat_interval_s, 0.001, 3600.0));
      while (!done_.wait_for(lock, interval, finished)) ending.beat();
    } else {
      done_.wait(lock, finished);
    }
    // The same rows give the same numbers (the Monte Carlo is seeded): the last sweep's
    // calibration is the run's when nothing was measured after it.
    if (last_of_ == std::pair(rows_->size(), measured_count_)) {
      ending.calibration = last_;
      return;
    }
  }
  calibration::CalibrationOptions options = options_now_;
  options.threads = calibration_threads_at_end();
  ending.calibration = calibrate_rows(std::span(rows_->data(), rows_->size()), options,
                                      measured_count_, planned_, nullptr);
  ending.computed_at_end = bool(ending.calibration);
}

void SweepCalibrator::calibrate_sweeps() {
  // Background work: a sweep's Monte Carlo yields to the engine and the instruments' replies,
  // until the run waits for it (run_waits_locked).
  std::unique_lock lock(mutex_);
  thread_id_ = ::gettid();
  if (!run_waits_) set_scheduling(0, background_scheduling());
  for (;;) {
    queued_.wait(lock, [&] { return stopping_ || !jobs_.empty(); });
    if (jobs_.empty()) return;
    Job job = std::move(jobs_.front());
    jobs_.pop_front();
    calibrating_ = true;
    if (run_waits_) job.options.threads = calibration_threads_at_end();
    lock.unlock();
    // What the other threads freed since the last calibration goes back to the system before
    // this one takes its working memory: resident free pages under it would add to the peak.
    ::malloc_trim(0);
    std::string why;
    RunCalibration calibration = calibrate_rows(std::span(job.rows->data(), job.row_count),
                                                job.options, job.measured, planned_, &why);
    job.rows.reset();  // the result is what is kept, not its input
    // Journaled at the usual priority: the recorder's lock must not wait for an idle core.
    set_scheduling(0, usual_scheduling());
    try {
      recorder_.record_sweep(
          records::SweepComplete{job.sweep.step, job.sweep.first_position, job.sweep.last_position,
                                 nullptr, calibration ? std::nullopt : std::optional(why)},
          calibration);
    } catch (const JournalBroken&) {
      // The engine meets the broken journal at its next record and ends the run.
    }
    const RunCalibration kept{nullptr, calibration.text};  // the text is what the end reuses
    calibration = {};
    // A calibration's working memory (and now its typed result, unless the report keeps the
    // last sweep's to the run's end) is freed in this thread's own malloc arena: handed back to
    // the system, so that the process's peak does not stack the arenas' high-water marks.
    ::malloc_trim(0);
    lock.lock();
    if (!run_waits_) set_scheduling(0, background_scheduling());
    if (kept) {
      last_ = kept;
      last_of_ = std::pair(job.row_count, job.measured);
    }
    calibrating_ = false;
    done_.notify_all();
  }
}

}  // namespace calbench::daemon
