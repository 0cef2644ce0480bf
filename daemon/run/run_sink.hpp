// What the consumers of a run implement: one call per kind of thing that happens to a run,
// every one but record() a no-op by default. The engine never sees a sink; it hands its records
// and live events to the RunRecorder (run_recorder.hpp), which journals and then hands them on.
#pragma once

#include <exception>
#include <functional>
#include <memory>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "calbench/calibration/calibrate.hpp"
#include "calbench/records/events.hpp"
#include "calbench/records/records.hpp"
#include "run_state.hpp"

namespace calbench::daemon {

// A calibration of a run, immutable and shared by every sink that keeps or renders it.
// `text` is its canonical compact JSON (calibration::to_json_text, the partial mark included),
// made once where it was computed; `result` is the typed value, handed to the sinks with the
// record that brings it and null where only the text is kept (the live status, a resumed run's
// last sweep read back from its journal, the last sweep's reused at the end). Empty (no text):
// none.
struct RunCalibration {
  std::shared_ptr<const calibration::CalibrationResult> result;
  std::shared_ptr<const std::string> text;
  explicit operator bool() const { return text != nullptr; }
};

// A record as the journal holds it. A sweep_complete's calibration is not in `record` (its tree
// is never built): it comes as `calibration`, empty for every other record and for a sweep
// whose calibration could not be computed.
struct JournaledRecord {
  records::Record record;
  RunCalibration calibration;
  template <class T>
  const T* get() const {
    return record.get<T>();
  }
};

// The run is over. end() may fail it: a sink that cannot write its final file calls fail(),
// which turns a completed run into a failed one and adds to the error.
struct RunEnding {
  RunState state = RunState::completed;
  std::string error;
  // The run's calibration (the last sweep's, or one of every reading when readings came after
  // it), set by the sweep calibrator's end(); `computed_at_end` when it is not the last sweep's.
  RunCalibration calibration;
  bool computed_at_end = false;
  // For ended(): what the journal holds once the end record is (or could not be) journaled,
  // as the recorder summarises it; null before.
  const records::JournalSummary* journal = nullptr;
  // The engine's heartbeat: an end() that waits (for a calibration under way, say) calls it at
  // least every beat_interval_s, so that a watchdog that wants the engine's beat does not take
  // a long final calibration for a hang. Empty: nobody listens.
  std::function<void()> beat{};
  double beat_interval_s = 1.0;
  void fail(const std::string& what) {
    if (state == RunState::completed) state = RunState::failed;
    error += (error.empty() ? "" : "; ") + what;
  }
};

class RunSink {
 public:
  virtual ~RunSink() = default;
  // A journaled (durable) record, in journal order, never two at once, from the thread whose
  // call of the recorder hands it on: the engine's, or the sweep calibrator's (its
  // sweep_complete, and a reading whose fdatasync it waited for). A sink that throws fails the
  // run (RunRecorder says how); the record stays journaled.
  virtual void record(const JournaledRecord& record) = 0;
  // What is not journaled: the engine's state changes, progress and prompts, for live views.
  virtual void live(const records::EventBody& event) { (void)event; }
  // The bench answered when opened: each instrument's name and identity (*IDN?).
  virtual void instruments_opened(const std::vector<std::pair<std::string, std::string>>& ids) {
    (void)ids;
  }
  // The engine has set the bench to work (the next move is commanded, or the meters are about
  // to integrate): work held back from the position before may go now, while the bench works.
  virtual void bench_busy() {}
  // The run is over and every record of the engine was handed over: a sink finishes what it
  // has under way and writes its final files, before the end record is journaled. Called in
  // the order the sinks were added; a sink that journals records (the sweep calibrator) has
  // journaled its last one when its end() returns.
  virtual void end(RunEnding& ending) { (void)ending; }
  // The end record is journaled (or could not be: then the state is interrupted): the run's
  // final state, for the files and views that show it.
  virtual void ended(const RunEnding& ending) { (void)ending; }
};

// The fan-out of a call to sinks (the recorder's, HeldUntilBenchBusy's): `call` on each sink in
// order, a sink that throws keeping the call from none after it. Returns the first error's
// message, nullopt when no sink threw.
template <class Sinks, class Call>
std::optional<std::string> call_each_sink(const Sinks& sinks, Call&& call) {
  std::optional<std::string> first;
  for (const auto& sink : sinks) try {
      call(*sink);
    } catch (const std::exception& e) {
      if (!first) first = e.what();
    }
  return first;
}

// Every sink's end(), in order: each one that cannot write its final files fails the run.
template <class Sinks>
void end_each_sink(const Sinks& sinks, RunEnding& ending) {
  for (const auto& sink : sinks) try {
      sink->end(ending);
    } catch (const std::exception& e) {
      ending.fail(std::string("cannot write the run's files: ") + e.what());
    }
}

}  // namespace calbench::daemon
