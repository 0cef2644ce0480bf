// The record store's side of a run: the daemon's one RunStoreWriter, whose own thread records
// run directories to the store (store::RecordStore), and the StoreSink a run adds to its
// recorder, which only tells the writer that a run directory changed (docs/architecture.md).
//
// The journal stays the source of truth and the store is derived from it: what is recorded is
// the StoredRun of the run directory as it is when the writer gets to it (stored_run.hpp), so
// that a record made late, twice or again by a rebuild is the same. A database that is away
// never fails or slows a run: the writer keeps what waits, tries again with a doubling backoff,
// and catches up when the database answers again. Nothing of a run waits for the store.
#pragma once

#include <chrono>
#include <condition_variable>
#include <cstddef>
#include <deque>
#include <filesystem>
#include <functional>
#include <memory>
#include <mutex>
#include <optional>
#include <string>
#include <string_view>
#include <thread>

#include "calbench/store/record_store.hpp"
#include "engine/run_log.hpp"
#include "run_sink.hpp"

namespace calbench::daemon {

struct StoreWriterOptions {
  // The first wait after the database did not answer, doubled at each failure up to the most.
  double first_backoff_s = 0.25;
  double max_backoff_s = 10;
  // What the writer's destruction waits at most for what is still queued (a stopping daemon).
  double drain_s = 10;
};

// Counts, for logs and tests.
struct StoreWriterCounts {
  std::size_t recorded = 0;   // runs new or changed in the store
  std::size_t unchanged = 0;  // runs the store held already as they are
  std::size_t failed = 0;     // runs dropped: the store refused them (logged)
  std::size_t pending = 0;    // run directories waiting (the one in hand included)
  bool connected = false;     // the store is open and its last call answered
};

class RunStoreWriter {
 public:
  using Log = std::function<void(LogLevel, const std::string&)>;
  using Open = std::function<std::unique_ptr<store::RecordStore>()>;

  // `open` opens the store (store::open_record_store of the location); `shown` names it in the
  // logs, without any secret. The first open is tried here, once: a StoreError bad_location or
  // schema is thrown (the daemon does not start on a store it can never use); any other failure
  // is logged and tried again on the writer's thread. `bench_id` identifies runs whose run.json
  // names no bench.
  RunStoreWriter(std::string shown, Open open, std::string bench_id, Log log,
                 StoreWriterOptions options = {});
  // Records what is queued for at most options.drain_s, then stops; what is left is recorded by
  // the next daemon's reconcile.
  ~RunStoreWriter();
  RunStoreWriter(const RunStoreWriter&) = delete;
  RunStoreWriter& operator=(const RunStoreWriter&) = delete;

  // Queues a run directory to be recorded; returns at once, never throws. A directory already
  // waiting is not queued twice (it is read when its turn comes).
  void record(const std::filesystem::path& run_dir) noexcept;
  // Queues every run directory under `runs_dir` that the store records (the reconcile at
  // start-up: a run the store misses, or holds as it was before a kill -9, is recorded). The
  // directories are read on the writer's thread, once the store is open: returns at once.
  void reconcile(const std::filesystem::path& runs_dir);

  // The store while it is open; null while the database cannot be reached.
  std::shared_ptr<store::RecordStore> store() const;
  const std::string& shown() const { return shown_; }
  const std::string& bench_id() const { return bench_id_; }
  StoreWriterCounts counts() const;
  // Until nothing waits (true), or `timeout` passed (false).
  bool wait_caught_up(std::chrono::duration<double> timeout) const;

 private:
  void run();
  // Records one directory; false when the database did not answer (the directory stays first).
  bool record_one(const std::filesystem::path& dir, std::unique_lock<std::mutex>& lock);
  bool open_locked(std::unique_lock<std::mutex>& lock);
  // Queues the run directories of reconcile_dir_ (read without the lock).
  void scan_locked(std::unique_lock<std::mutex>& lock);
  void note_unreachable_locked(const std::string& why);

  const std::string shown_;
  const Open open_;
  const std::string bench_id_;
  const Log log_;
  const StoreWriterOptions options_;

  mutable std::mutex mutex_;
  mutable std::condition_variable changed_;  // the queue, the store, the counts or stopping
  std::shared_ptr<store::RecordStore> store_;
  std::deque<std::filesystem::path> queue_;
  std::optional<std::filesystem::path> reconcile_dir_;  // a reconcile asked for, not yet read
  bool scanning_ = false;
  bool in_hand_ = false;  // queue_.front() is being recorded
  double backoff_s_ = 0;
  bool away_logged_ = false;
  bool stopping_ = false;
  std::chrono::steady_clock::time_point drain_until_{};
  StoreWriterCounts counts_;
  std::thread thread_;  // last: it starts once the rest is set
};

// Tells the writer of a run's directory when the store's record of it changes: once the
// bench answered (run.json holds the instruments and the state "running"), and once the run
// ended (run.json holds its final state, calibration.json its last calibration). Added after
// RunInfoFile. Never throws into the recorder, never waits.
class StoreSink : public RunSink {
 public:
  StoreSink(std::shared_ptr<RunStoreWriter> writer, std::filesystem::path run_dir)
      : writer_(std::move(writer)), dir_(std::move(run_dir)) {}
  void record(const JournaledRecord&) override {}
  void instruments_opened(const std::vector<std::pair<std::string, std::string>>&) override {
    writer_->record(dir_);
  }
  void ended(const RunEnding&) override { writer_->record(dir_); }

 private:
  const std::shared_ptr<RunStoreWriter> writer_;
  const std::filesystem::path dir_;
};

// The store's location for a daemon: `given` (calbenchd --store, else the bench config's
// `store`), DATA/records.sqlite when it is empty; a relative SQLite path ("records.sqlite",
// "sqlite:lab/records.sqlite") is taken under `data_dir`. Any other location is as given.
std::string store_location_for(std::string_view given, const std::filesystem::path& data_dir);
// `location` without its secrets, for logs and errors: a URI's password ("postgresql://u:PW@h"
// -> "postgresql://u@h") and the value of a password key ("password=PW" -> "password=..."), a
// URI's query keys read percent-decoded as libpq reads them ("pass%77ord=PW" -> "pass%77ord=...",
// and sslpassword).
std::string store_location_shown(std::string_view location);
// The daemon's writer for the store at store_location_for(given, data_dir), opened with
// store::open_record_store, logging to spdlog's default logger. Throws store::StoreError for a
// location that can never be used (bad_location, schema).
std::shared_ptr<RunStoreWriter> open_store_writer(std::string_view given,
                                                  const std::filesystem::path& data_dir,
                                                  std::string bench_id, double retry_max_s);

}  // namespace calbench::daemon
