// A failed run resumes like an interrupted one; a partial calibration says it is partial.
#include <gtest/gtest.h>

#include <thread>

#include "calbench/records/journal.hpp"
#include "engine/run_files.hpp"
#include "fake_bench.hpp"
#include "test_time.hpp"

namespace calbench::daemon::testing {
namespace {

using nlohmann::json;

TEST(EngineResume, StateFromJournalTakesTheStateAfterTheLastResumed) {
  const json start{{"type", "start"}}, resumed{{"type", "resumed"}},
      failed{{"type", "end"}, {"state", "failed"}},
      completed{{"type", "end"}, {"state", "completed"}},
      shutdown{{"type", "shutdown"}, {"state", "interrupted"}};
  const auto state = [](std::vector<json> lines) { return state_from_journal(typed(lines)); };
  EXPECT_EQ(state({start}), RunState::interrupted);
  EXPECT_EQ(state({start, failed}), RunState::failed);
  EXPECT_EQ(state({start, failed, resumed}), RunState::interrupted);
  EXPECT_EQ(state({start, failed, resumed, completed}), RunState::completed);
  EXPECT_EQ(state({start, failed, resumed, failed, resumed}), RunState::interrupted);
  // Journals written before failed runs could resume read as before.
  EXPECT_EQ(state({start, shutdown, resumed, completed}), RunState::completed);
  EXPECT_EQ(state({start, shutdown}), RunState::interrupted);
}

TEST(EngineResume, AFailedRunResumesToCompletionMeasuringEveryPositionOnce) {
  EngineRun r("failed-resume");
  bool broken = true;
  int measures = 0;
  r.io.hook = [&](const std::string& op, const std::string& instrument) {
    // The z meter dies at the 14th position (in the Z sweep) and stays dead.
    if (op == "measure" && instrument == "dmm-z" && ++measures >= 14 && broken)
      throw BenchFault("dmm-z: no reply to READ? within 1 s", "dmm-z", "READ?", true);
  };
  RunSnapshot s = r.run();
  ASSERT_EQ(s.state, RunState::failed);
  EXPECT_EQ(state_from_journal(typed(r.records())), RunState::failed);
  EXPECT_EQ(s.done, 13u);

  // The calibration of 13 of 18 positions is marked partial.
  const json partial = json::parse(slurp(r.dir / "calibration.json"));
  EXPECT_EQ(partial.value("partial", false), true) << partial.dump();
  EXPECT_EQ(partial.value("positions_used", 0), 13);
  EXPECT_EQ(partial.value("positions_planned", 0), 18);
  EXPECT_EQ(s.calibration_json().value("partial", false), true);
  for (const json& sweep : r.records_of("sweep_complete"))
    EXPECT_EQ(sweep["calibration"].value("partial", false), true) << "before the last sweep";

  broken = false;
  const std::size_t calls_before = r.io.calls().size();
  s = r.run(true);
  ASSERT_EQ(s.state, RunState::completed) << s.last_error;
  EXPECT_EQ(state_from_journal(typed(r.records())), RunState::completed);
  // Instruments re-checked and stages homed before anything is measured.
  const auto calls = r.io.calls();
  std::vector<std::string> first_ops;
  for (std::size_t i = calls_before; i < calls.size() && first_ops.size() < 3; ++i)
    if (calls[i].op == "open" || calls[i].op == "home" || calls[i].op == "measure")
      first_ops.push_back(calls[i].op);
  EXPECT_EQ(first_ops, (std::vector<std::string>{"open", "home", "home"}));

  const auto times = r.times_measured();
  ASSERT_EQ(times.size(), 18u);
  for (const auto& [position, n] : times) EXPECT_EQ(n, 1) << "position " << position;
  EXPECT_EQ(r.records_of("resumed").size(), 1u);
  const json whole = json::parse(slurp(r.dir / "calibration.json"));
  EXPECT_FALSE(whole.contains("partial")) << "the whole plan is measured";
  EXPECT_FALSE(whole.contains("positions_used"));
}

TEST(EngineResume, AResumeResetsTheDrivesLatchedAlarmJournaledBeforeHoming) {
  EngineRun r("alarm-resume");
  int moves = 0;
  bool stalls = true;
  r.io.hook = [&](const std::string& op, const std::string& instrument) {
    // The sweep stage stalls on its 5th move: the drive latches alarm 2 and the run fails.
    if (op == "move" && instrument == "sweep" && ++moves == 5 && stalls) {
      r.io.latched_alarm["sweep"] = "2 (stall / following error)";
      throw BenchFault("sweep: alarm 2 (stall / following error) in register 0x000A (alarm)",
                       "sweep", "move to 40.0000 deg", false);
    }
  };
  RunSnapshot s = r.run();
  ASSERT_EQ(s.state, RunState::failed);
  EXPECT_TRUE(r.records_of("alarm_reset").empty()) << "nothing to reset at the start";

  stalls = false;
  const std::size_t calls_before = r.io.calls().size();
  s = r.run(true);
  ASSERT_EQ(s.state, RunState::completed) << s.last_error;
  const auto resets = r.records_of("alarm_reset");
  ASSERT_EQ(resets.size(), 1u);
  EXPECT_EQ(resets[0]["stage"], "sweep");
  EXPECT_EQ(resets[0]["alarm"], "2 (stall / following error)");
  EXPECT_TRUE(r.io.latched_alarm.empty());
  // The alarm is reset before the stage is homed, and homing comes before any move.
  const auto calls = r.io.calls();
  std::vector<std::string> sweep_ops;
  for (std::size_t i = calls_before; i < calls.size() && sweep_ops.size() < 3; ++i)
    if (calls[i].instrument == "sweep" &&
        (calls[i].op == "reset_alarm" || calls[i].op == "home" || calls[i].op == "move"))
      sweep_ops.push_back(calls[i].op);
  EXPECT_EQ(sweep_ops, (std::vector<std::string>{"reset_alarm", "home", "move"}));
  const auto times = r.times_measured();
  ASSERT_EQ(times.size(), 18u);
  for (const auto& [position, n] : times) EXPECT_EQ(n, 1) << "position " << position;
}

}  // namespace
}  // namespace calbench::daemon::testing

namespace calbench::daemon::testing {
namespace {

// tests/daemon/data/legacy-prompt-run was written by calbenchd before the records library:
// two prompts, a meter and a stage fault, pause and resume, then SIGTERM at the second prompt
// (13 of 19 positions) and a resume to the end. Cut at its shutdown record, it is the run as
// SIGTERM left it: this version resumes it where it stopped.
TEST(EngineResume, AJournalWrittenBeforeTheRecordsLibraryResumesWhereItStopped) {
  EngineRun r("legacy-resume");
  const fs::path legacy = source_dir / "tests" / "daemon" / "data" / "legacy-prompt-run";
  const json run = json::parse(slurp(legacy / "run.json"));
  r.sequence =
      sequences::parse_sequence(run.at("sequence_text").get<std::string>(), "run.json", r.bench);
  std::string cut;
  {
    std::ifstream in(legacy / "journal.jsonl");
    for (std::string line; std::getline(in, line);) {
      cut += line + "\n";
      if (json::parse(line).at("type") == "shutdown") break;
    }
  }
  { std::ofstream(r.dir / "journal.jsonl") << cut; }
  fs::copy_file(legacy / "run.json", r.dir / "run.json");
  EXPECT_EQ(state_from_journal(typed(r.records())), RunState::interrupted);
  const std::size_t records_before = r.records().size();

  r.run(true, {}, false);
  // The operator answers the prompt that was waiting when the daemon stopped.
  const auto deadline =
      std::chrono::steady_clock::now() + test_support::within(std::chrono::seconds(20));
  while (r.campaign->snapshot().state != RunState::waiting_for_operator &&
         !r.campaign->finished() && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(std::chrono::milliseconds(5));
  EXPECT_TRUE(r.campaign->acknowledge());
  r.campaign->join();
  const RunSnapshot s = r.campaign->snapshot();
  ASSERT_EQ(s.state, RunState::completed) << s.last_error;

  const auto times = r.times_measured();
  ASSERT_EQ(times.size(), 19u);
  for (const auto& [position, n] : times) EXPECT_EQ(n, 1) << "position " << position;
  // Only the prompt that was not acknowledged is asked again.
  const auto records = r.records();
  std::vector<std::size_t> asked;
  for (std::size_t k = records_before; k < records.size(); ++k)
    if (records[k].at("type") == "prompt") asked.push_back(records[k].at("step"));
  EXPECT_EQ(asked, std::vector<std::size_t>{7});
  // readings.csv was written from the old records, then appended: it agrees with the journal.
  const std::string csv = slurp(r.dir / "readings.csv");
  EXPECT_EQ(csv, derive_from_journal(r.dir / "journal.jsonl").readings_csv);
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 20);
  EXPECT_EQ(csv.substr(0, csv.find('\n') + 1), std::string(records::readings_csv_header()));
  const json calibration = json::parse(slurp(r.dir / "calibration.json"));
  EXPECT_FALSE(calibration.contains("partial"));
  // The resumed record says how the meters were configured: the report shows it.
  const records::JournalContents contents = records::read_journal(r.dir / "journal.jsonl");
  const records::Resumed* resumed = nullptr;
  for (const auto& record : contents.records)
    if (const auto* p = record.get<records::Resumed>()) resumed = p;
  ASSERT_TRUE(resumed && resumed->bench);
  ASSERT_EQ(resumed->bench->meters.size(), 3u);
  EXPECT_EQ(resumed->bench->meters[0].nplc, 1.0);
  EXPECT_EQ(resumed->bench->meters[0].samples_per_position, 3);
  EXPECT_NE(slurp(r.dir / "report.html").find("NPLC 1 at 50 Hz mains (0.02 s)"), std::string::npos);
}

}  // namespace
}  // namespace calbench::daemon::testing
