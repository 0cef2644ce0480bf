#include "derived_worker.hpp"

#include <malloc.h>
#include <pthread.h>
#include <sched.h>
#include <sys/resource.h>
#include <unistd.h>

#include <span>

#include "run_files.hpp"

namespace calbench::daemon {

std::shared_ptr<const std::string> calibrate_sweep(const SweepCalibration& sweep,
                                                   const calibration::CalibrationOptions& options,
                                                   std::string* why) {
  const std::span<const calibration::PackedReading> rows =
      sweep.rows ? std::span(sweep.rows->data(), sweep.row_count)
                 : std::span<const calibration::PackedReading>();
  nlohmann::json partial = nlohmann::json::object();
  if (sweep.measured < sweep.planned)
    partial = {{"partial", true},
               {"positions_used", sweep.measured},
               {"positions_planned", sweep.planned}};
  return calibrate_rows_text(rows, options, partial, why);
}

DerivedWorker::DerivedWorker(std::unique_ptr<ReadingsCsv> readings_csv,
                             calibration::CalibrationOptions options)
    : readings_csv_(std::move(readings_csv)), options_(std::move(options)) {
  // Named, so that `top -H` and /proc/PID/task say which is which.
  rows_thread_ = std::thread([this] {
    ::pthread_setname_np(::pthread_self(), "calbench-csv");
    append_rows();
  });
  sweeps_thread_ = std::thread([this] {
    ::pthread_setname_np(::pthread_self(), "calbench-calib");
    calibrate_sweeps();
  });
}

DerivedWorker::~DerivedWorker() {
  {
    std::lock_guard lock(mutex_);
    stopping_ = true;
  }
  rows_queued_.notify_all();
  sweep_queued_.notify_all();
  rows_thread_.join();
  sweeps_thread_.join();
}

void DerivedWorker::append_row(records::Reading reading) {
  {
    std::unique_lock lock(mutex_);
    work_done_.wait(lock, [&] { return rows_.size() < max_rows_queued; });
    rows_.push_back(std::move(reading));
  }
  rows_queued_.notify_one();
}

void DerivedWorker::calibrate(SweepCalibration sweep) {
  {
    std::lock_guard lock(mutex_);
    sweeps_.push_back(std::move(sweep));
  }
  sweep_queued_.notify_one();
}

std::vector<SweepCalibration> DerivedWorker::take_finished() {
  std::lock_guard lock(mutex_);
  return std::exchange(finished_, {});
}

std::vector<SweepCalibration> DerivedWorker::drain() {
  std::unique_lock lock(mutex_);
  work_done_.wait(lock,
                  [&] { return rows_.empty() && !appending_ && sweeps_.empty() && !calibrating_; });
  return std::exchange(finished_, {});
}

std::optional<std::string> DerivedWorker::csv_error() const {
  std::lock_guard lock(mutex_);
  return csv_error_;
}

std::size_t DerivedWorker::rows_waiting() const {
  std::lock_guard lock(mutex_);
  return rows_.size();
}

// Stopping finishes the queues first: every journaled reading gets its row.
void DerivedWorker::append_rows() {
  std::unique_lock lock(mutex_);
  for (;;) {
    rows_queued_.wait(lock, [&] { return stopping_ || !rows_.empty(); });
    if (rows_.empty()) return;
    const std::vector<records::Reading> rows(std::make_move_iterator(rows_.begin()),
                                             std::make_move_iterator(rows_.end()));
    rows_.clear();
    // After a failed append the file is rebuilt from the journal at the end; no more rows.
    const bool skip = csv_error_.has_value();
    appending_ = true;
    lock.unlock();
    std::optional<std::string> error;
    if (!skip) try {
        readings_csv_->append(rows);
      } catch (const std::exception& e) {
        error = e.what();
      }
    lock.lock();
    if (error && !csv_error_) csv_error_ = error;
    appending_ = false;
    work_done_.notify_all();
    if (stopping_) continue;
    lock.unlock();
    std::this_thread::sleep_for(rows_gather_time);
    lock.lock();
  }
}

void DerivedWorker::calibrate_sweeps() {
  // Background work: a sweep's Monte Carlo must not take a core from the engine and the
  // instruments' replies. SCHED_IDLE runs it only on a core nothing else wants (a nice value
  // still takes its share: at nice 10 about a tenth, enough to slow the positions measured
  // while it runs); the engine waits for the last one at the run's end, when the core is free.
  sched_param idle{};
  if (::sched_setscheduler(0, SCHED_IDLE, &idle) != 0)
    ::setpriority(PRIO_PROCESS, static_cast<id_t>(::gettid()), 19);
  std::unique_lock lock(mutex_);
  for (;;) {
    sweep_queued_.wait(lock, [&] { return stopping_ || !sweeps_.empty(); });
    if (sweeps_.empty()) return;
    SweepCalibration sweep = std::move(sweeps_.front());
    sweeps_.pop_front();
    calibrating_ = true;
    lock.unlock();
    sweep.calibration = calibrate_sweep(sweep, options_, &sweep.not_computed);
    sweep.rows.reset();  // the result is what is kept, not its input
    // A calibration's working memory (fits, Monte Carlo) is freed here, in this thread's own
    // malloc arena: handed back to the system, so that the process's peak does not stack the
    // arenas' high-water marks.
    ::malloc_trim(0);
    lock.lock();
    finished_.push_back(std::move(sweep));
    calibrating_ = false;
    work_done_.notify_all();
  }
}

}  // namespace calbench::daemon
