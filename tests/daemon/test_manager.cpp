// The Manager against a fake bench: shutdown, probing, planning without the lock, run
// summaries, damaged runs, resuming failed runs, secrets and modes of the run files.
#include <gtest/gtest.h>
#include <sys/stat.h>
#include <unistd.h>

#include <algorithm>
#include <filesystem>
#include <fstream>
#include <future>
#include <regex>
#include <thread>

#include "calbench/base/files.hpp"
#include "calbench/records/run_info.hpp"
#include "engine/event_bus.hpp"
#include "engine/manager.hpp"
#include "engine/plan.hpp"
#include "engine/readings_json.hpp"
#include "fake_bench_io.hpp"
#include "journal_lines.hpp"

namespace calbench::daemon {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace std::chrono_literals;
using test::FakeBenchIo;

const fs::path source_dir = CALBENCH_SOURCE_DIR;

std::string slurp(const fs::path& p) { return base::read_file(p).value_or(""); }

void spit(const fs::path& p, const std::string& text) {
  std::ofstream(p, std::ios::binary | std::ios::trunc) << text;
}

unsigned mode_of(const fs::path& p) {
  struct stat st {};
  EXPECT_EQ(::stat(p.c_str(), &st), 0) << p;
  return st.st_mode & 0777;
}

const std::string quick_check = slurp(source_dir / "sequences" / "quick-check.json");

// quick-check with the X sweep made `count` positions long.
std::string big_sequence(long count) {
  json s = json::parse(quick_check);
  s["steps"][2]["step_deg"] = 360.0 / double(count);
  s["steps"][2]["count"] = count;
  return s.dump();
}

class ManagerTest : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("calbench-manager-" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "-" +
            std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    bench_text_ = slurp(source_dir / "config" / "sim-bench.json");
    bench_ = instruments::parse_bench_config(bench_text_, "sim-bench.json");
  }
  void TearDown() override {
    manager_.reset();
    fs::remove_all(dir_);
  }

  // A new daemon on the same data directory (the previous one is shut down first).
  Manager& start(ManagerOptions options = {}, bool hold_probe = false) {
    manager_.reset();
    auto io = std::make_unique<FakeBenchIo>(bench_);
    io_ = io.get();
    if (hold_probe) io_->probe_gate.hold();
    options.data_dir = dir_ / "data";
    options.software_version = "test";
    if (options.bench_text.empty()) options.bench_text = bench_text_;
    manager_ = std::make_unique<Manager>(bench_, options, std::move(io), events_);
    return *manager_;
  }

  // A run of quick-check to its end; returns its id.
  std::string completed_run() {
    const ApiResult r = manager_->submit(quick_check);
    EXPECT_EQ(r.status, 201) << r.body.dump();
    manager_->wait_idle();
    return r.body.value("id", "");
  }

  fs::path run_dir(const std::string& id) const { return dir_ / "data" / "runs" / id; }

  // A run of quick-check held at its first position (the measure gate held); its id.
  std::string held_run() {
    io_->measure_gate.hold();
    const ApiResult r = manager_->submit(quick_check);
    EXPECT_EQ(r.status, 201) << r.body.dump();
    EXPECT_TRUE(io_->measure_gate.wait_arrived(1));
    return r.body.value("id", "");
  }

  // The data directory as SIGKILL (a crash, systemd's watchdog) leaves it while the engine
  // measures position `at` of quick-check: copied while the engine is held there, then put in
  // place of what the daemon that made it left after its own shutdown. `stopping`: SIGTERM had
  // begun to stop the run when the copy was made.
  std::string crashed_run(int at, bool stopping = false) {
    Manager& m = start();
    io_->measure_gate.hold();
    const ApiResult r = m.submit(quick_check);
    EXPECT_EQ(r.status, 201) << r.body.dump();
    io_->measure_gate.allow(at);
    EXPECT_TRUE(io_->measure_gate.wait_arrived(at + 1));
    if (stopping) m.shut_down();
    EXPECT_TRUE(fs::exists(dir_ / "data" / "current-run"));
    fs::copy(dir_ / "data", dir_ / "crashed", fs::copy_options::recursive);
    m.shut_down();
    io_->measure_gate.release();
    m.wait_idle();
    manager_.reset();
    fs::remove_all(dir_ / "data");
    fs::rename(dir_ / "crashed", dir_ / "data");
    return r.body.value("id", "");
  }

  // How many times each position was journaled, and the records of each type.
  std::pair<std::map<std::size_t, int>, std::map<std::string, int>> journal_counts(
      const std::string& id) const {
    std::map<std::size_t, int> readings;
    std::map<std::string, int> types;
    for (const json& rec : testing::raw_journal(run_dir(id) / "journal.jsonl")) {
      ++types[rec["type"].get<std::string>()];
      if (rec["type"] == "reading") ++readings[rec["position"].get<std::size_t>()];
    }
    return {readings, types};
  }

  json listed(const std::string& id) const {
    const ApiResult r = manager_->list_runs();
    EXPECT_EQ(r.status, 200);
    for (const json& run : r.body["runs"])
      if (run["id"] == id) return run;
    ADD_FAILURE() << "run " << id << " not listed: " << r.body.dump();
    return json();
  }

  fs::path dir_;
  std::string bench_text_;
  instruments::BenchConfig bench_;
  EventBus events_;
  FakeBenchIo* io_ = nullptr;
  std::unique_ptr<Manager> manager_;
};

// --- shutdown ------------------------------------------------------------------------------

TEST_F(ManagerTest, AfterShutDownEveryMutationIsRefusedWith503AndTheRunStaysResumable) {
  Manager& m = start();
  io_->measure_gate.hold();
  const ApiResult first = m.submit(quick_check);
  ASSERT_EQ(first.status, 201);
  const std::string id = first.body["id"];
  ASSERT_TRUE(io_->measure_gate.wait_arrived(1));

  m.shut_down();  // SIGTERM: the campaign is in the middle of its first measurement
  const ApiResult again = m.submit(quick_check);
  EXPECT_EQ(again.status, 503);
  EXPECT_EQ(again.body, json({{"error", "calbenchd is shutting down"}}));
  for (const char* action : {"pause", "resume", "abort", "ack"}) {
    const ApiResult c = m.control(id, action);
    EXPECT_EQ(c.status, 503) << action;
    EXPECT_EQ(c.body.value("error", ""), "calbenchd is shutting down") << action;
  }
  EXPECT_EQ(m.list_runs().status, 200);  // reads still work while the engine drains
  EXPECT_EQ(m.run_status(id).status, 200);

  io_->measure_gate.release();
  m.wait_idle();
  EXPECT_EQ(m.submit(quick_check).status, 503);
  EXPECT_EQ(m.run_status(id).body["state"], "interrupted");
  EXPECT_EQ(m.run_status(id).body["progress"]["done"], 1);
  EXPECT_EQ(io_->calls("home"), 2);  // the run's own homing only: nothing else took the bench

  // The next daemon resumes it to the end, every position once.
  Manager& next = start();
  ASSERT_EQ(next.control(id, "resume").status, 202);
  next.wait_idle();
  EXPECT_EQ(next.run_status(id).body["state"], "completed");
  std::map<std::size_t, int> readings;
  for (const json& r : testing::raw_journal(run_dir(id) / "journal.jsonl"))
    if (r["type"] == "reading") ++readings[r["position"].get<std::size_t>()];
  EXPECT_EQ(readings.size(), 18u);
  for (const auto& [position, n] : readings) EXPECT_EQ(n, 1) << "position " << position;
}

TEST_F(ManagerTest, WaitIdleKeepsTheDrainingCampaignInItsSlot) {
  Manager& m = start();
  io_->measure_gate.hold();
  const ApiResult first = m.submit(quick_check);
  ASSERT_EQ(first.status, 201);
  ASSERT_TRUE(io_->measure_gate.wait_arrived(1));
  auto waiting = std::async(std::launch::async, [&] { m.wait_idle(); });
  // wait_idle is now joining the campaign; give it time to get there on a loaded machine.
  std::this_thread::sleep_for(300ms);
  ASSERT_EQ(waiting.wait_for(0s), std::future_status::timeout);
  const ApiResult second = m.submit(quick_check);
  EXPECT_EQ(second.status, 409) << second.body.dump();
  EXPECT_EQ(m.bench_status().body["campaign"], first.body["id"]);
  io_->measure_gate.release();
  waiting.get();
  EXPECT_EQ(m.run_status(first.body["id"]).body["state"], "completed");
  EXPECT_EQ(io_->calls("open"), 1);
}

// --- probing -------------------------------------------------------------------------------

TEST_F(ManagerTest, TheBenchIsProbedAtStartInTheBackground) {
  Manager& m = start({}, /*hold_probe=*/true);  // the constructor does not wait for the probe
  ASSERT_TRUE(io_->probe_gate.wait_arrived(1));
  auto status = std::async(std::launch::async, [&] { return m.bench_status(); });
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(status.wait_for(0s), std::future_status::timeout);  // it waits for the probe
  io_->probe_gate.release();
  const json bench = status.get().body;
  ASSERT_EQ(bench["instruments"].size(), 5u);
  for (const json& i : bench["instruments"]) {
    EXPECT_TRUE(i["connected"].get<bool>()) << i.dump();
    if (i["kind"] == "meter") {
      EXPECT_EQ(i["identity"], "HEWLETT-PACKARD,34401A,0,fake");
    }
  }
  EXPECT_TRUE(bench["probed"].is_string());
  EXPECT_EQ(io_->calls("probe"), 1);
  EXPECT_EQ(io_->calls("open"), 0);
}

TEST_F(ManagerTest, ProbesOnRequestAtMostOncePerIntervalAndNeverDuringACampaign) {
  ManagerOptions slow;
  slow.probe_interval = std::chrono::hours(1);
  Manager& m = start(slow);
  m.wait_idle();  // the probe at start has ended
  for (int k = 0; k < 5; ++k) EXPECT_EQ(m.bench_status().status, 200);
  EXPECT_EQ(io_->calls("probe"), 1);  // the one at start

  ManagerOptions eager;
  eager.probe_interval = 0ms;
  Manager& e = start(eager);
  e.wait_idle();
  for (int k = 0; k < 5; ++k) e.bench_status();
  EXPECT_EQ(io_->calls("probe"), 6);

  io_->measure_gate.hold();
  ASSERT_EQ(e.submit(quick_check).status, 201);
  ASSERT_TRUE(io_->measure_gate.wait_arrived(1));
  for (int k = 0; k < 5; ++k) EXPECT_EQ(e.bench_status().status, 200);
  EXPECT_EQ(io_->calls("probe"), 6);
  io_->measure_gate.release();
  e.wait_idle();
  EXPECT_EQ(io_->probes_during_campaign(), 0);
}

TEST_F(ManagerTest, ACampaignStartWaitsForTheProbeInProgress) {
  Manager& m = start({}, /*hold_probe=*/true);
  ASSERT_TRUE(io_->probe_gate.wait_arrived(1));
  auto submitted = std::async(std::launch::async, [&] { return m.submit(quick_check); });
  std::this_thread::sleep_for(200ms);
  EXPECT_EQ(submitted.wait_for(0s), std::future_status::timeout);
  EXPECT_EQ(io_->calls("open"), 0);
  io_->probe_gate.release();
  EXPECT_EQ(submitted.get().status, 201);
  m.wait_idle();
  EXPECT_EQ(io_->calls("open"), 1);
  EXPECT_EQ(io_->probes_during_campaign(), 0);
}

// --- planning ------------------------------------------------------------------------------

TEST_F(ManagerTest, BusyIsAnsweredBeforeTheBodyIsRead) {
  Manager& m = start();
  io_->measure_gate.hold();
  ASSERT_EQ(m.submit(quick_check).status, 201);
  ASSERT_TRUE(io_->measure_gate.wait_arrived(1));
  EXPECT_EQ(m.submit("this is not JSON {").status, 409);
  EXPECT_EQ(m.submit(big_sequence(50'000'000)).status, 409);  // never parsed, never planned
  io_->measure_gate.release();
  m.wait_idle();
}

TEST_F(ManagerTest, PlanningHoldsNoLockAndASecondSubmitIsBusy) {
  test::Gate planning;
  ManagerOptions options;
  options.planner = [&](const sequences::Sequence& s, const instruments::BenchConfig& b) {
    planning.pass();
    return make_plan(s, b);
  };
  Manager& m = start(options);
  completed_run();
  planning.hold();

  auto submitted = std::async(std::launch::async, [&] { return m.submit(quick_check); });
  ASSERT_TRUE(planning.wait_arrived(2));  // the second plan is being built, and held there
  auto listing = std::async(std::launch::async, [&] { return m.list_runs(); });
  const bool answered = listing.wait_for(20s) == std::future_status::ready;
  EXPECT_TRUE(answered) << "GET /api/v1/runs waited for the plan";
  auto other = std::async(std::launch::async, [&] { return m.submit(quick_check); });
  const bool busy = other.wait_for(20s) == std::future_status::ready;
  EXPECT_TRUE(busy) << "a second POST waited for the plan";
  planning.release();
  if (answered) {
    EXPECT_EQ(listing.get().body["runs"].size(), 1u);
  }
  if (busy) {
    EXPECT_EQ(other.get().status, 409);
  }
  EXPECT_EQ(submitted.get().status, 201);
  m.wait_idle();
  EXPECT_EQ(planning.arrived(), 2);
}

// --- run summaries -------------------------------------------------------------------------

TEST_F(ManagerTest, ListingRunsReadsEachRunsFilesOnceUntilTheyChange) {
  Manager& m = start();
  std::vector<std::string> ids;
  for (int k = 0; k < 4; ++k) ids.push_back(completed_run());
  // The runs ended in this manager: their recorders handed their summaries over, and no
  // listing reads a journal.
  EXPECT_EQ(m.summaries_computed(), 0u);
  const json first = m.list_runs().body;
  ASSERT_EQ(first["runs"].size(), 4u);
  for (const json& r : first["runs"]) {
    EXPECT_EQ(r["state"], "completed");
    EXPECT_EQ(r["progress"]["done"], 18);
    EXPECT_EQ(r["progress"]["total"], 18);
  }
  const std::size_t after_first = m.summaries_computed();
  EXPECT_EQ(after_first, 0u);
  for (int k = 0; k < 5; ++k) EXPECT_EQ(m.list_runs().body, first);
  EXPECT_EQ(m.summaries_computed(), after_first);

  // A changed journal is read again, and only that one.
  {
    std::ofstream(run_dir(ids[1]) / "journal.jsonl", std::ios::app)
        << R"({"type":"end","state":"aborted","error":"by hand"})"
        << "\n";
  }
  EXPECT_EQ(listed(ids[1])["state"], "aborted");
  EXPECT_EQ(m.summaries_computed(), after_first + 1);

  // A restarted daemon reads each run once, and finds what the recorders had summarised.
  Manager& next = start();
  const json again = next.list_runs().body;
  next.list_runs();
  EXPECT_EQ(next.summaries_computed(), 4u);
  for (std::size_t k = 0; k < 4; ++k) {
    if (first["runs"][k]["id"] != ids[1]) {
      EXPECT_EQ(again["runs"][k], first["runs"][k]);
    }
  }
}

// --- readings as JSON -------------------------------------------------------------------------

TEST(ReadingsJson, EveryRowOfReadingsCsvWithItsUnitsInTheKeys) {
  const std::string csv =
      slurp(source_dir / "tests" / "daemon" / "data" / "legacy-run" / "readings.csv");
  const json rows = readings_json(csv).at("readings");
  std::size_t lines = 0;
  for (const char c : csv) lines += c == '\n';
  ASSERT_EQ(rows.size(), lines - 1);
  // The first row: 2,0,X,0,90,90,10.16335,8.46855,8.65348,9.16515138993e-05,...
  const json& first = rows[0];
  EXPECT_EQ(first.at("step"), 2);
  EXPECT_EQ(first.at("position"), 0);
  EXPECT_EQ(first.at("axis"), "X");
  EXPECT_EQ(first.at("angle_deg"), 0.0);
  EXPECT_EQ(first.at("sweep_deg"), 90.0);
  EXPECT_EQ(first.at("index_deg"), 90.0);
  EXPECT_EQ(first.at("u_x_v"), 10.16335);
  EXPECT_EQ(first.at("u_y_v"), 8.46855);
  EXPECT_EQ(first.at("u_z_v"), 8.65348);
  EXPECT_EQ(first.at("u_x_sd_v"), 9.16515138993e-05);
  EXPECT_EQ(first.at("samples"), 3);
  EXPECT_EQ(first.at("f_x_g"), 1.0);
  EXPECT_EQ(first.at("time_s"), 2.11646270752);
  EXPECT_EQ(first.size(), 17u) << first.dump();
  EXPECT_FALSE(first.contains("u_x")) << "a voltage's key says its unit";
}

TEST(ReadingsJson, ADwellRowHasNullsWhereItsCellsAreEmptyAndUnknownColumnsKeepTheirNames) {
  const json rows = readings_json(
                        "# a comment\n"
                        "step,position,axis,angle_deg,u_x,samples,extra,note\r\n"
                        "4,7,,,1.5,,2.5,text\r\n"
                        "\n")
                        .at("readings");
  ASSERT_EQ(rows.size(), 1u);
  EXPECT_EQ(rows[0], (json{{"step", 4},
                           {"position", 7},
                           {"axis", nullptr},
                           {"angle_deg", nullptr},
                           {"u_x_v", 1.5},
                           {"samples", nullptr},
                           {"extra", 2.5},
                           {"note", "text"}}));
  EXPECT_EQ(readings_json("").at("readings"), json::array());
}

TEST_F(ManagerTest, ARunsReadingsAreServedAsJsonRowsOfItsReadingsCsv) {
  Manager& m = start();
  const std::string id = completed_run();
  const ApiResult r = m.readings(id);
  ASSERT_EQ(r.status, 200) << r.body.dump();
  EXPECT_EQ(r.body, readings_json(slurp(run_dir(id) / "readings.csv")));
  EXPECT_EQ(r.body.at("readings").size(), 18u);
  fs::remove(run_dir(id) / "readings.csv");
  EXPECT_EQ(m.readings(id).status, 404);
}

// --- damaged runs --------------------------------------------------------------------------

TEST_F(ManagerTest, ADamagedRunIsListedAsDamagedAndEverythingElseWorks) {
  Manager& m = start();
  const std::string good = completed_run();
  const auto copy = [&](const std::string& name) {
    fs::copy(run_dir(good), run_dir(name), fs::copy_options::recursive);
    return run_dir(name);
  };
  {
    const fs::path d = copy("bad-journal-line");
    std::string j = slurp(d / "journal.jsonl");
    j.insert(j.find('\n') + 1, "{\"type\": \"reading\", garbage\n");
    spit(d / "journal.jsonl", j);
  }
  {
    const fs::path d = copy("wrong-type");
    json run = json::parse(slurp(d / "run.json"));
    run["total_positions"] = "eighteen";
    spit(d / "run.json", run.dump());
  }
  spit(copy("garbage-calibration") / "calibration.json", "\x01garbage");
  fs::remove(copy("no-journal") / "journal.jsonl");
  spit(copy("run-json-not-json") / "run.json", "{\"id\":");
  {
    const fs::path d = copy("record-not-object");
    std::ofstream(d / "journal.jsonl", std::ios::app) << "[1,2,3]\n{\"type\":\"end\"}\n";
  }

  const ApiResult list = m.list_runs();
  ASSERT_EQ(list.status, 200);
  ASSERT_EQ(list.body["runs"].size(), 7u);
  const std::map<std::string, std::string> expected{
      {"bad-journal-line", "journal.jsonl:2: not a JSON record"},
      {"wrong-type", "run.json: /total_positions"},
      {"garbage-calibration", "calibration.json: "},
      {"no-journal", "journal.jsonl is missing"},
      {"run-json-not-json", "run.json: "},
      {"record-not-object", "journal.jsonl: record "}};
  for (const json& r : list.body["runs"]) {
    const std::string id = r["id"];
    if (id == good) {
      EXPECT_EQ(r["state"], "completed");
      EXPECT_FALSE(r.contains("damaged"));
      continue;
    }
    ASSERT_TRUE(expected.count(id)) << id;
    EXPECT_EQ(r["state"], "damaged") << id;
    ASSERT_TRUE(r.contains("damaged") && r["damaged"].is_string()) << r.dump();
    EXPECT_NE(r["damaged"].get<std::string>().find(expected.at(id)), std::string::npos)
        << id << ": " << r["damaged"];
  }

  for (const auto& [id, reason] : expected) {
    EXPECT_EQ(m.run_status(id).status, 200) << id;
    EXPECT_EQ(m.run_status(id).body["state"], "damaged") << id;
    const ApiResult resume = m.control(id, "resume");
    EXPECT_EQ(resume.status, 409) << id;
    EXPECT_NE(resume.body.value("error", "").find("damaged"), std::string::npos) << resume.body;
    EXPECT_TRUE(resume.body.contains("damaged")) << id;
    EXPECT_NE(m.calibration(id).status, 500) << id;
    (void)m.run_file(id, "report.html");  // must not throw
  }
  EXPECT_EQ(m.calibration("garbage-calibration").status, 409);
  EXPECT_EQ(m.calibration(good).status, 200);
  EXPECT_EQ(io_->calls("open"), 1);  // nothing was resumed from position 0
  // The bench is still usable.
  EXPECT_EQ(listed(completed_run())["state"], "completed");
}

// --- failed runs ---------------------------------------------------------------------------

TEST_F(ManagerTest, AFailedRunCanBeResumedOnceTheFaultIsCleared) {
  Manager& m = start();
  io_->measure_gate.hold();
  const ApiResult r = m.submit(quick_check);
  ASSERT_EQ(r.status, 201);
  const std::string id = r.body["id"];
  // Four positions measure, the fifth meets a persistent fault.
  io_->measure_gate.allow(4);
  ASSERT_TRUE(io_->measure_gate.wait_arrived(5));
  io_->fail_measurements(true);
  io_->measure_gate.release();
  m.wait_idle();
  ASSERT_EQ(m.run_status(id).body["state"], "failed");
  EXPECT_EQ(m.run_status(id).body["progress"]["done"], 4);

  io_->fail_measurements(false);
  const ApiResult resumed = m.control(id, "resume");
  ASSERT_EQ(resumed.status, 202) << resumed.body.dump();
  m.wait_idle();
  const json status = m.run_status(id).body;
  EXPECT_EQ(status["progress"]["done"], 18);
  std::map<std::size_t, int> readings;
  for (const json& rec : testing::raw_journal(run_dir(id) / "journal.jsonl"))
    if (rec["type"] == "reading") ++readings[rec["position"].get<std::size_t>()];
  EXPECT_EQ(readings.size(), 18u);
  for (const auto& [position, n] : readings) EXPECT_EQ(n, 1) << "position " << position;

  const ApiResult completed_again = m.control(id, "resume");
  EXPECT_EQ(completed_again.status, 409);
}

// --- automatic resume after a crash (docs/operations.md) ----------------------------------

TEST_F(ManagerTest, ARunTheDaemonDiedUnderIsResumedAtStartUpAndMeasuresEachPositionOnce) {
  const std::string id = crashed_run(4);
  {
    const json journal_before = testing::raw_journal(run_dir(id) / "journal.jsonl");
    ASSERT_FALSE(journal_before.empty());
    EXPECT_EQ(journal_before.back()["type"], "reading") << "a crash leaves no shutdown record";
  }
  Manager& m = start();
  const AutoResumeReport& report = m.auto_resume_report();
  EXPECT_EQ(report.run, id);
  EXPECT_TRUE(report.resumed) << report.reason;
  EXPECT_EQ(report.attempt, 1);
  EXPECT_EQ(report.max_attempts, 3);
  m.wait_idle();
  const json status = m.run_status(id).body;
  EXPECT_EQ(status["state"], "completed") << status.dump();
  EXPECT_EQ(status["progress"]["done"], 18);
  EXPECT_EQ(status["auto_resumes"], 1);
  EXPECT_EQ(json::parse(slurp(run_dir(id) / "run.json"))["auto_resumes"], 1);
  const auto [readings, types] = journal_counts(id);
  EXPECT_EQ(readings.size(), 18u);
  for (const auto& [position, n] : readings) EXPECT_EQ(n, 1) << "position " << position;
  EXPECT_EQ(types.at("start"), 1);
  EXPECT_EQ(types.at("resumed"), 1);
  EXPECT_EQ(types.at("end"), 1);
  EXPECT_EQ(types.count("shutdown"), 0u);
  EXPECT_FALSE(fs::exists(dir_ / "data" / "current-run")) << "the run has ended";

  // It ended: a later start finds nothing to resume.
  Manager& again = start();
  EXPECT_TRUE(again.auto_resume_report().run.empty());
}

TEST_F(ManagerTest, AutomaticResumesAreBoundedAndAnOperatorsResumeCountsAfresh) {
  const std::string id = crashed_run(2);
  // Three automatic resumes in a row already died with the daemon: the fourth is not tried.
  json run = json::parse(slurp(run_dir(id) / "run.json"));
  run["auto_resumes"] = 3;
  spit(run_dir(id) / "run.json", run.dump());
  Manager& m = start();
  EXPECT_EQ(m.auto_resume_report().run, id);
  EXPECT_FALSE(m.auto_resume_report().resumed);
  EXPECT_NE(m.auto_resume_report().reason.find("resumed automatically 3 times in a row"),
            std::string::npos)
      << m.auto_resume_report().reason;
  EXPECT_FALSE(fs::exists(dir_ / "data" / "current-run")) << "decided once, not at every start";
  json status = m.run_status(id).body;
  EXPECT_EQ(status["state"], "interrupted");
  EXPECT_EQ(status["auto_resumes"], 3);
  EXPECT_EQ(status["progress"]["done"], 2);

  // The operator resumes it: the count starts again from 0.
  ASSERT_EQ(m.control(id, "resume").status, 202);
  m.wait_idle();
  status = m.run_status(id).body;
  EXPECT_EQ(status["state"], "completed");
  EXPECT_FALSE(status.contains("auto_resumes")) << status.dump();
  EXPECT_EQ(json::parse(slurp(run_dir(id) / "run.json"))["auto_resumes"], 0);
  const fs::path path = run_dir(id) / "run.json";
  EXPECT_EQ(records::run_info_text(records::read_run_info(path)), slurp(path));
}

TEST_F(ManagerTest, NoAutomaticResumeWhenItIsOffOrSigtermWasStoppingTheRun) {
  const std::string id = crashed_run(3);
  ManagerOptions off;
  off.max_auto_resumes = 0;  // calbenchd --no-auto-resume
  Manager& m = start(off);
  EXPECT_FALSE(m.auto_resume_report().resumed);
  EXPECT_NE(m.auto_resume_report().reason.find("--no-auto-resume"), std::string::npos)
      << m.auto_resume_report().reason;
  EXPECT_EQ(m.run_status(id).body["state"], "interrupted");
  manager_.reset();

  // SIGTERM had begun to stop the run (and the daemon was killed before it had written its
  // shutdown record): an operator's stop all the same.
  fs::remove_all(dir_ / "data");
  const std::string stopped = crashed_run(3, true);
  Manager& next = start();
  EXPECT_EQ(next.auto_resume_report().run, stopped);
  EXPECT_FALSE(next.auto_resume_report().resumed);
  EXPECT_NE(next.auto_resume_report().reason.find("SIGTERM"), std::string::npos)
      << next.auto_resume_report().reason;
  next.wait_idle();
  EXPECT_EQ(next.run_status(stopped).body["state"], "interrupted");

  // A run stopped by SIGTERM to the end (its journal's shutdown record): nothing is left to
  // decide at the next start.
  io_->measure_gate.hold();
  ASSERT_EQ(next.control(stopped, "resume").status, 202);
  ASSERT_TRUE(io_->measure_gate.wait_arrived(1));
  next.shut_down();
  io_->measure_gate.release();
  next.wait_idle();
  EXPECT_FALSE(fs::exists(dir_ / "data" / "current-run"));
  Manager& last = start();
  EXPECT_TRUE(last.auto_resume_report().run.empty());
  EXPECT_EQ(last.run_status(stopped).body["state"], "interrupted");
}

// --- secrets and modes ---------------------------------------------------------------------

TEST_F(ManagerTest, RunJsonCarriesNoSecretAndRunDirectoriesArePrivate) {
  json bench = json::parse(bench_text_);
  bench["daemon"] = {{"listen", "127.0.0.1:8470"}, {"token", "tok-5ecr3t-0123456789abcdef"}};
  bench["meters"][0]["Password"] = "hunter2-hunter2";
  bench["site"] = {{"upload", {{"api_secret", "s3cr3t-upload-key"}}}};
  ManagerOptions options;
  options.bench_text = bench.dump(2);
  start(options);
  fs::permissions(dir_ / "data" / "runs", fs::perms::all);  // as an older daemon left it
  start(options);
  const std::string id = completed_run();

  const std::string text = slurp(run_dir(id) / "run.json");
  for (const char* secret : {"tok-5ecr3t", "hunter2", "s3cr3t-upload"})
    EXPECT_EQ(text.find(secret), std::string::npos) << secret;
  const json run = json::parse(text);
  EXPECT_EQ(run["bench"]["daemon"]["token"], "<redacted>");
  EXPECT_EQ(run["bench"]["daemon"]["listen"], "127.0.0.1:8470");
  EXPECT_EQ(run["bench"]["meters"][0]["Password"], "<redacted>");
  EXPECT_EQ(run["bench"]["site"]["upload"]["api_secret"], "<redacted>");
  EXPECT_EQ(run["bench"]["meters"][0]["name"], "dmm-x");
  for (const auto& entry : fs::directory_iterator(run_dir(id)))
    EXPECT_EQ(slurp(entry.path()).find("tok-5ecr3t"), std::string::npos) << entry.path();
  EXPECT_EQ(mode_of(run_dir(id)), 0750u);
  EXPECT_EQ(mode_of(dir_ / "data" / "runs"), 0750u);
}

// --- the run queue ---------------------------------------------------------------------------

std::string queued_body(const std::string& sequence) {
  json s = json::parse(sequence);
  s["queue"] = true;
  return s.dump();
}

// The ids of "started" events on the bus, in order.
std::vector<std::string> started_runs(const EventBus& events) {
  std::vector<std::string> ids;
  for (const Event& e : const_cast<EventBus&>(events).wait_after(0, 0ms))
    if (e.type == "started") ids.push_back(e.data()["run"]);
  return ids;
}

TEST_F(ManagerTest, QueuedRunsWaitWhileACampaignRunsAndStartInOrder) {
  Manager& m = start();
  io_->measure_gate.hold();
  const ApiResult first = m.submit(quick_check);
  ASSERT_EQ(first.status, 201);
  ASSERT_TRUE(io_->measure_gate.wait_arrived(1));

  const ApiResult a = m.submit(queued_body(quick_check));
  ASSERT_EQ(a.status, 202) << a.body.dump();
  EXPECT_EQ(a.body["queued"], true);
  EXPECT_EQ(a.body["queue_position"], 0);
  EXPECT_EQ(a.body["total_positions"], 18);
  const ApiResult b = m.submit(queued_body(quick_check));
  ASSERT_EQ(b.status, 202) << b.body.dump();
  EXPECT_EQ(b.body["queue_position"], 1);
  // Without "queue" the answer stays 409, before the body is parsed.
  EXPECT_EQ(m.submit("not JSON {").status, 409);
  EXPECT_EQ(m.submit(quick_check).status, 409);

  const json list = m.list_runs().body;
  ASSERT_EQ(list["queue"].size(), 2u) << list.dump();
  EXPECT_EQ(list["queue"][0]["id"], a.body["id"]);
  EXPECT_EQ(list["queue"][1]["id"], b.body["id"]);
  EXPECT_EQ(listed(a.body["id"])["state"], "queued");
  EXPECT_EQ(listed(b.body["id"])["queue_position"], 1);
  EXPECT_EQ(m.run_status(b.body["id"]).body["state"], "queued");
  // The queued run is on the disk, without the "queue" key in its sequence.
  const json run = json::parse(slurp(run_dir(a.body["id"]) / "run.json"));
  EXPECT_EQ(run["state"], "queued");
  EXPECT_FALSE(run["sequence"].contains("queue"));
  std::vector<std::string> keys;
  for (const auto& [key, value] : run.items()) keys.push_back(key);
  EXPECT_EQ(keys, (std::vector<std::string>{"bench", "id", "queued", "schema", "sequence",
                                            "sequence_text", "software_version", "started", "state",
                                            "total_positions"}));
  EXPECT_EQ(run["started"], "");
  // Pause, resume and ack make no sense for it.
  EXPECT_EQ(m.control(a.body["id"], "pause").status, 409);

  io_->measure_gate.release();
  m.wait_idle();  // the queue counts as busy: all three have run
  for (const json& id : {first.body["id"], a.body["id"], b.body["id"]}) {
    EXPECT_EQ(m.run_status(id).body["state"], "completed") << id;
    // Each run.json, written by the manager and the campaign, is what RunInfo writes back.
    const fs::path path = run_dir(id) / "run.json";
    EXPECT_EQ(records::run_info_text(records::read_run_info(path)), slurp(path)) << id;
  }
  EXPECT_EQ(started_runs(events_),
            (std::vector<std::string>{first.body["id"], a.body["id"], b.body["id"]}));
  EXPECT_TRUE(m.list_runs().body["queue"].empty());
  EXPECT_EQ(io_->calls("open"), 3);
}

TEST_F(ManagerTest, PausingARunThatIsPausedAlreadyIsRefusedSayingSo) {
  Manager& m = start();
  const std::string id = held_run();
  EXPECT_EQ(m.control(id, "pause").status, 202);
  const ApiResult again = m.control(id, "pause");
  EXPECT_EQ(again.status, 409) << again.body.dump();
  EXPECT_EQ(again.body.value("error", ""), "run " + id + " is already paused");
  EXPECT_EQ(again.body.value("state", ""), "paused");
  EXPECT_EQ(m.control(id, "resume").status, 202);
  EXPECT_EQ(m.control(id, "pause").status, 202) << "paused again after the resume";
  EXPECT_EQ(m.control(id, "abort").status, 202);
  io_->measure_gate.release();
  m.wait_idle();
}

TEST_F(ManagerTest, RunIdsSortAsTheRunsWereSubmittedAlsoWithinOneSecond) {
  Manager& m = start();
  std::vector<std::string> submitted{held_run()};
  for (int k = 0; k < 4; ++k) {
    const ApiResult queued = m.submit(queued_body(quick_check));
    ASSERT_EQ(queued.status, 202) << queued.body.dump();
    submitted.push_back(queued.body["id"]);
  }
  std::vector<std::string> listed_ids;
  const json list = m.list_runs().body;
  for (const json& run : list["runs"]) listed_ids.push_back(run["id"]);
  EXPECT_EQ(listed_ids, submitted);
  for (const std::string& id : submitted) EXPECT_EQ(m.control(id, "abort").status, 202) << id;
  io_->measure_gate.release();
  m.wait_idle();
}

TEST_F(ManagerTest, EveryTimeOfTheApiIsIsoToTheMicrosecondSoAQueuedRunStartsAfterTheEnd) {
  Manager& m = start();
  const std::string first = held_run();
  const ApiResult queued = m.submit(queued_body(quick_check));
  ASSERT_EQ(queued.status, 202) << queued.body.dump();
  io_->measure_gate.release();
  m.wait_idle();
  const std::regex iso_us(R"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{6}Z)");
  const json before = listed(first);
  const json after = listed(queued.body["id"]);
  for (const json& run : {before, after})
    for (const char* key : {"started", "ended"})
      EXPECT_TRUE(std::regex_match(run.value(key, ""), iso_us)) << key << ": " << run.dump();
  const json run = json::parse(slurp(run_dir(queued.body["id"]) / "run.json"));
  EXPECT_TRUE(std::regex_match(run.value("queued", ""), iso_us)) << run.dump();
  // The queued run started when the first had ended, and the texts sort so.
  EXPECT_GE(after["started"].get<std::string>(), before["ended"].get<std::string>())
      << before.dump() << "\n"
      << after.dump();
  const json bench = m.bench_status().body;
  EXPECT_TRUE(std::regex_match(bench.value("probed", ""), iso_us)) << bench.dump();
}

TEST_F(ManagerTest, AbortingAQueuedRunRemovesIt) {
  Manager& m = start();
  io_->measure_gate.hold();
  ASSERT_EQ(m.submit(quick_check).status, 201);
  ASSERT_TRUE(io_->measure_gate.wait_arrived(1));
  const std::string a = m.submit(queued_body(quick_check)).body["id"];
  const std::string b = m.submit(queued_body(quick_check)).body["id"];
  const ApiResult aborted = m.control(a, "abort");
  EXPECT_EQ(aborted.status, 202) << aborted.body.dump();
  EXPECT_EQ(aborted.body["removed"], true);
  EXPECT_FALSE(fs::exists(run_dir(a)));
  EXPECT_FALSE(m.valid_run_id(a));
  EXPECT_EQ(m.queued(), std::vector<std::string>{b});
  EXPECT_EQ(m.run_status(b).body["queue_position"], 0);
  io_->measure_gate.release();
  m.wait_idle();
  EXPECT_EQ(m.run_status(b).body["state"], "completed");
  EXPECT_EQ(io_->calls("open"), 2);
}

TEST_F(ManagerTest, TheQueueSurvivesARestartOfTheDaemon) {
  Manager& m = start();
  const std::string first = held_run();
  const std::string a = m.submit(queued_body(quick_check)).body["id"];
  const std::string b = m.submit(queued_body(quick_check)).body["id"];
  m.shut_down();  // SIGTERM: the campaign stays resumable, the queue stays on the disk
  io_->measure_gate.release();
  m.wait_idle();
  EXPECT_EQ(m.run_status(first).body["state"], "interrupted");
  EXPECT_EQ(json::parse(slurp(run_dir(a) / "run.json"))["state"], "queued");

  Manager& next = start();
  next.wait_idle();
  EXPECT_EQ(next.run_status(a).body["state"], "completed");
  EXPECT_EQ(next.run_status(b).body["state"], "completed");
  EXPECT_EQ(next.run_status(first).body["state"], "interrupted");
}

// kill -9 after the dispatcher took a run from the queue (run.json "created", the current-run
// mark naming it) and before its journal held a record, or while the journal of a run accepted
// on a free bench was still empty: neither has measured anything, and both wait in the queue
// again, in the order they were first queued or accepted, instead of being listed as damaged.
TEST_F(ManagerTest, ARunKilledBeforeItsJournalBeganWaitsInTheQueueAgain) {
  Manager& m = start();
  const std::string first = held_run();
  const std::string a = m.submit(queued_body(quick_check)).body["id"];
  const std::string b = m.submit(queued_body(quick_check)).body["id"];
  m.shut_down();
  io_->measure_gate.release();
  m.wait_idle();
  manager_.reset();

  // a: taken from the queue by the dispatcher, as start_queued_locked leaves it.
  records::RunInfo taken = records::read_run_info(run_dir(a) / "run.json");
  taken.state = "created";
  taken.started = "2026-12-25T03:33:40.000000Z";
  records::write_run_info(run_dir(a) / "run.json", taken);
  spit(dir_ / "data" / "current-run", json{{"run", a}, {"state", "running"}}.dump() + "\n");
  // b: accepted on a free bench (never queued), its journal created and still empty.
  records::RunInfo accepted = records::read_run_info(run_dir(b) / "run.json");
  accepted.state = "created";
  accepted.started = *accepted.queued;  // accepted after a was queued
  accepted.queued.reset();
  records::write_run_info(run_dir(b) / "run.json", accepted);
  spit(run_dir(b) / "journal.jsonl", "");

  Manager& next = start();
  std::vector<std::string> requeued = next.requeued_at_start();
  std::sort(requeued.begin(), requeued.end());
  EXPECT_EQ(requeued, (std::vector<std::string>{a, b}));
  EXPECT_TRUE(next.auto_resume_report().run.empty());
  EXPECT_TRUE(next.auto_resume_report().reason.empty()) << next.auto_resume_report().reason;
  next.wait_idle();
  EXPECT_EQ(next.run_status(a).body["state"], "completed") << next.run_status(a).body.dump();
  EXPECT_EQ(next.run_status(b).body["state"], "completed") << next.run_status(b).body.dump();
  EXPECT_EQ(next.run_status(first).body["state"], "interrupted");
  const records::RunInfo ran_a = records::read_run_info(run_dir(a) / "run.json");
  const records::RunInfo ran_b = records::read_run_info(run_dir(b) / "run.json");
  EXPECT_EQ(ran_a.queued, taken.queued);
  EXPECT_EQ(ran_b.queued, accepted.started);  // its place: when it was accepted
  EXPECT_LT(ran_a.started, ran_b.started);
  for (const std::string& id : {a, b}) {
    const auto [readings, types] = journal_counts(id);
    EXPECT_EQ(readings.size(), 18u) << id;
    for (const auto& [position, count] : readings) EXPECT_EQ(count, 1) << id << " " << position;
    EXPECT_EQ(types.at("start"), 1) << id;
  }
}

TEST_F(ManagerTest, QueueOnAFreeBenchStartsAtOnceAndABadQueueValueIsNamed) {
  Manager& m = start();
  const ApiResult r = m.submit(queued_body(quick_check));
  EXPECT_EQ(r.status, 201) << r.body.dump();
  m.wait_idle();
  EXPECT_EQ(m.run_status(r.body["id"]).body["state"], "completed");

  json bad = json::parse(quick_check);
  bad["queue"] = "yes";
  const ApiResult refused = m.submit(bad.dump());
  ASSERT_EQ(refused.status, 400);
  EXPECT_EQ(refused.body["errors"][0]["pointer"], "/queue");
}

TEST_F(ManagerTest, TheQueueIsBounded) {
  ManagerOptions options;
  options.max_queued = 2;
  Manager& m = start(options);
  io_->measure_gate.hold();
  ASSERT_EQ(m.submit(quick_check).status, 201);
  ASSERT_TRUE(io_->measure_gate.wait_arrived(1));
  EXPECT_EQ(m.submit(queued_body(quick_check)).status, 202);
  EXPECT_EQ(m.submit(queued_body(quick_check)).status, 202);
  const ApiResult full = m.submit(queued_body(quick_check));
  EXPECT_EQ(full.status, 409);
  EXPECT_EQ(full.body["error"], "the queue is full (2 runs)");
  io_->measure_gate.release();
  m.wait_idle();
}

TEST(RedactedConfig, ReplacesEverySecretKeyAtAnyDepth) {
  const json r = redacted_config(
      R"({"daemon":{"token":"a","TOKEN_FILE":"b"},"x":[{"db_password":"c"},{"Secret":{"k":1}}],"keep":"d"})");
  EXPECT_EQ(
      r,
      json::parse(
          R"({"daemon":{"token":"<redacted>","TOKEN_FILE":"<redacted>"},"x":[{"db_password":"<redacted>"},{"Secret":"<redacted>"}],"keep":"d"})"));
  EXPECT_TRUE(redacted_config("not json").is_null());
}

}  // namespace
}  // namespace calbench::daemon

namespace calbench::daemon {
namespace {

// Under systemd's watchdog a run one of whose instrument calls can outlast WatchdogSec is
// refused at submission, naming the field (watchdog_check.hpp); without one it runs.
TEST_F(ManagerTest, ARunWhoseReadingsCanOutlastTheWatchdogIsRefusedNamingTheField) {
  bench_.time_scale = 1.0;  // the deadlines as on a real bench
  json slow = json::parse(quick_check);
  slow["meter"]["nplc"] = 100;
  slow["meter"]["samples_per_position"] = 512;
  ManagerOptions watched;
  watched.watchdog_s = 600;
  Manager& m = start(watched);
  const ApiResult refused = m.submit(slow.dump());
  ASSERT_EQ(refused.status, 400) << refused.body.dump();
  EXPECT_EQ(refused.body["error"], "the sequence cannot run under calbenchd's watchdog");
  ASSERT_EQ(refused.body["errors"].size(), 1u) << refused.body.dump();
  EXPECT_EQ(refused.body["errors"][0]["pointer"], "/meter/samples_per_position");
  EXPECT_EQ(refused.body["errors"][0]["source"], "request body");
  // 512 x 4.004 s on the simulated TCP meters (their deadline x 1.25 + 1 s).
  EXPECT_NE(refused.body["errors"][0]["reason"].get<std::string>().find(
                "takes 2050 s on healthy instruments (its time-outs allow 2564 s)"),
            std::string::npos)
      << refused.body.dump();
  EXPECT_TRUE(m.list_runs().body["runs"].empty()) << "a refused run leaves nothing behind";

  bench_.time_scale = 0.01;  // as in sim-bench.json: the run is aborted, its park settles fast
  Manager& unwatched = start();
  io_->measure_gate.hold();
  const ApiResult accepted = unwatched.submit(slow.dump());
  ASSERT_EQ(accepted.status, 201) << accepted.body.dump();
  EXPECT_EQ(unwatched.control(accepted.body["id"], "abort").status, 202);
  io_->measure_gate.release();
  unwatched.wait_idle();
}

}  // namespace
}  // namespace calbench::daemon
