// How a campaign's records are kept: the recorder with every sink a run has (readings.csv, the
// sweep calibrator, calibration.json, the event stream, the live status, run.json, the report),
// built for a run directory by whoever starts the campaign. The engine sees only the recorder.
#pragma once

#include <filesystem>
#include <memory>
#include <string>

#include "calbench/instruments/bench_config.hpp"
#include "calbench/sequences/sequence.hpp"
#include "engine/plan.hpp"
#include "live_status.hpp"
#include "run_recorder.hpp"

namespace calbench::daemon {

class EventBus;
class RunStoreWriter;
class RunSummaries;

struct RunRecording {
  std::unique_ptr<RunRecorder> recorder;
  std::shared_ptr<const LiveStatus> status;  // what the status answers show, kept by a sink
};

// For a new run (an empty run directory but run.json) or, with `resume`, a run whose journal is
// in `dir`: read once, readings.csv made to agree with it (a crash between a reading's record and
// its row leaves it behind), the live calibration's rows and the last calibration taken back.
// Throws records::JournalError for a journal that cannot be read. `summaries`, when given, is
// handed the run's summary when it ends (RunSummaryKeeper). `store`, when given, records the run
// to the record store (StoreSink).
RunRecording record_run(const std::string& id, const std::filesystem::path& dir,
                        const sequences::Sequence& sequence, const Plan& plan,
                        const instruments::BenchConfig& bench, EventBus& events, bool resume,
                        const RunSummaries* summaries = nullptr,
                        std::shared_ptr<RunStoreWriter> store = nullptr);

}  // namespace calbench::daemon
