#include "run_recording.hpp"

#include "calbench/records/run_info.hpp"
#include "engine/budget_inputs.hpp"
#include "engine/run_files.hpp"
#include "event_stream_sink.hpp"
#include "file_sinks.hpp"
#include "held_until_bench_busy.hpp"
#include "readings_csv_sink.hpp"
#include "run_summary_keeper.hpp"
#include "store_sink.hpp"
#include "sweep_calibrator.hpp"
#include "webhook_sink.hpp"

namespace calbench::daemon {

namespace {

// run.json's `equipment` (what the submit checked, with the certificates that feed the budget),
// null where there is none or no run.json can be read: the data sheet then stands in.
nlohmann::json equipment_of_run(const std::filesystem::path& dir) {
  try {
    return records::read_run_info(dir / "run.json").equipment.value_or(nullptr);
  } catch (const std::exception&) {
    return nullptr;
  }
}

}  // namespace

RunRecording record_run(const std::string& id, const std::filesystem::path& dir,
                        const sequences::Sequence& sequence, const Plan& plan,
                        const instruments::BenchConfig& bench, EventBus& events, bool resume,
                        const RunSummaries* summaries, std::shared_ptr<RunStoreWriter> store) {
  const std::filesystem::path journal = dir / "journal.jsonl";
  RunSnapshot initial;
  initial.id = id;
  initial.total = plan.positions.size();
  JournalDerived derived;
  derived.readings_csv = std::string(records::readings_csv_header());
  if (resume) {
    // One pass over the journal: what was done, readings.csv as it must be, the rows.
    derived = derive_from_journal(journal);
    initial.done = derived.summary.measured_count;
    // Kept as text, like the sweeps' to come; the tree is let go.
    if (!derived.summary.calibration.is_null())
      initial.calibration.text =
          std::make_shared<const std::string>(derived.summary.calibration.dump(
              -1, ' ', false, nlohmann::json::error_handler_t::replace));
    derived.summary.calibration = nullptr;
  }
  std::vector<PlannedSweep> sweeps;
  for (const auto& [first, last] : plan.sweeps)
    sweeps.push_back({plan.positions[last].step, first, last});
  std::vector<std::string> step_types;
  for (const sequences::Step& step : sequence.steps)
    step_types.emplace_back(sequences::name_of(step));

  RunRecording recording;
  recording.recorder = std::make_unique<RunRecorder>(journal, derived.summary);
  RunRecorder& recorder = *recording.recorder;
  // First: its end() journals the last sweeps, which every sink after it sees.
  recorder.add(std::make_unique<SweepCalibrator>(
      recorder, std::move(sweeps), plan.positions.size(),
      calibration_options_for(bench, sequence.meter, equipment_of_run(dir)),
      derived.calibration_rows, derived.summary.measured,
      MeasuredConditions{bench.environment, derived.summary.conditions}));
  derived.calibration_rows = std::vector<calibration::Reading>();  // freed: `= {}` would not
  // The live status, which the recorder shares with the status answers: before the event
  // stream, so that a client told of a state (or of the run's end) finds it in the status.
  auto status = std::make_shared<LiveStatus>(std::move(initial), std::move(step_types));
  recording.status = status;
  struct Shared : RunSink {
    explicit Shared(std::shared_ptr<LiveStatus> s) : status(std::move(s)) {}
    void record(const JournaledRecord& r) override { status->record(r); }
    void live(const records::EventBody& e) override { status->live(e); }
    void ended(const RunEnding& e) override { status->ended(e); }
    std::shared_ptr<LiveStatus> status;
  };
  recorder.add(std::make_unique<Shared>(std::move(status)));
  // What they cost the engine, and the threads they wake, come while the bench works.
  auto held = std::make_unique<HeldUntilBenchBusy>();
  held->add(std::make_unique<EventStreamSink>(events, id));
  // A file that differs from the journal's readings is written anew first.
  held->add(std::make_unique<ReadingsCsvSink>(
      std::make_unique<ReadingsCsv>(dir / "readings.csv", derived.readings_csv), journal));
  std::string().swap(derived.readings_csv);  // freed: a move from an empty one keeps the buffer
  recorder.add(std::move(held));
  recorder.add(std::make_unique<CalibrationJsonFile>(dir / "calibration.json"));
  recorder.add(std::make_unique<RunInfoFile>(dir / "run.json"));
  recorder.add(std::make_unique<ReportFile>(
      dir, plan.positions.empty() ? std::nullopt : std::optional(plan.positions.size() - 1)));
  // After RunInfoFile: run.json holds the run's end when the summary is made.
  if (summaries) recorder.add(std::make_unique<RunSummaryKeeper>(*summaries, id, dir / "run.json"));
  // After RunInfoFile: the run's record is made from run.json, on the store writer's thread.
  if (store) recorder.add(std::make_unique<StoreSink>(std::move(store), dir));
  // Last: it tells of the end once the run's files hold it.
  if (bench.notify)
    recorder.add(
        std::make_unique<WebhookSink>(shared_webhook_poster(*bench.notify), id, bench.name));
  return recording;
}

}  // namespace calbench::daemon
