// The consumers of a run's records that need not hold the engine up: readings.csv's appends
// (in order, fdatasync'd) and the calibration at each sweep's end, each on a thread of its own
// (a row never waits behind a calibration's Monte Carlo). The engine journals a reading
// (durable) and goes on to the next position; it takes the finished calibrations back between
// positions and journals them itself (one journal writer).
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <thread>
#include <vector>

#include "calbench/calibration/calibrate.hpp"
#include "calbench/calibration/types.hpp"
#include "calbench/records/records.hpp"

namespace calbench::daemon {

class ReadingsCsv;

// A sweep's end: the calibration of the rows measured so far.
struct SweepCalibration {
  std::size_t step = 0, first_position = 0, last_position = 0;
  // Every row so far, in journal order: the first row_count of *rows. The engine goes on
  // appending after them (the store never moves them: campaign.cpp), so a sweep shares the
  // rows rather than copying them; they are let go once calibrated.
  std::shared_ptr<const std::vector<calibration::PackedReading>> rows;
  std::size_t row_count = 0;
  std::size_t measured = 0, planned = 0;  // positions, for the partial mark
  // The result: the calibration JSON as compact text (partial marked), or null and why.
  std::shared_ptr<const std::string> calibration;
  std::string not_computed;
};

class DerivedWorker {
 public:
  DerivedWorker(std::unique_ptr<ReadingsCsv> readings_csv, calibration::CalibrationOptions options);
  ~DerivedWorker();  // finishes what is queued
  DerivedWorker(const DerivedWorker&) = delete;
  DerivedWorker& operator=(const DerivedWorker&) = delete;

  // After an append the rows thread lets this much time pass before it takes the next rows:
  // the rows queued meanwhile (at --time-scale 0 some twenty) go in one write and one
  // fdatasync, and append_row, finding the thread not waiting, wakes nothing. On a real bench
  // positions are seconds apart: each row is appended and fdatasync'd on its own, at once.
  static constexpr std::chrono::milliseconds rows_gather_time{20};

  // Rows queued and not yet taken by the rows thread, at most: append_row waits beyond it, so
  // that a disk that stalls holds the engine back instead of the rows growing in memory. At
  // --time-scale 0 a batch holds some twenty rows; a real bench never comes near it.
  static constexpr std::size_t max_rows_queued = 1024;

  // Queued, not waited for (unless max_rows_queued are): readings.csv follows the journal by
  // at most the rows journaled within rows_gather_time and those of the batch being written
  // and fdatasync'd; a crash leaves it that far behind, and resume rebuilds it from the
  // journal. A failed append is seen by the engine a few positions later (csv_error).
  void append_row(records::Reading reading);
  void calibrate(SweepCalibration sweep);
  // The calibrations finished so far (in the order asked), without waiting.
  std::vector<SweepCalibration> take_finished();
  // Waits until everything queued is done; then the calibrations not yet taken.
  std::vector<SweepCalibration> drain();
  // An append failed (the error of the first): readings.csv must be rebuilt from the journal.
  std::optional<std::string> csv_error() const;
  // Rows queued that the rows thread has not taken yet (not those of the batch under way).
  std::size_t rows_waiting() const;

 private:
  void append_rows();
  void calibrate_sweeps();

  std::unique_ptr<ReadingsCsv> readings_csv_;
  const calibration::CalibrationOptions options_;
  mutable std::mutex mutex_;
  // One for each waiter, so that a row queued wakes the rows thread alone.
  std::condition_variable rows_queued_, sweep_queued_, work_done_;
  std::deque<records::Reading> rows_;
  std::deque<SweepCalibration> sweeps_;
  std::vector<SweepCalibration> finished_;
  std::optional<std::string> csv_error_;
  bool appending_ = false, calibrating_ = false;
  bool stopping_ = false;
  std::thread rows_thread_, sweeps_thread_;
};

// The calibration JSON text of a sweep's rows with its partial mark (positions used of planned).
std::shared_ptr<const std::string> calibrate_sweep(const SweepCalibration& sweep,
                                                   const calibration::CalibrationOptions& options,
                                                   std::string* why);

}  // namespace calbench::daemon
