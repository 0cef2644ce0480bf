// The reference equipment's due dates checked again when a run is resumed (an operator's
// resume, and the automatic one at start-up), not only at submission: the Manager with its
// record store (DATA/records.sqlite, a real SQLite file) against a fake bench.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>

#include "calbench/base/files.hpp"
#include "calbench/records/run_info.hpp"
#include "calbench/store/record_store.hpp"
#include "engine/event_bus.hpp"
#include "engine/manager.hpp"
#include "fake_bench_io.hpp"
#include "run/store_sink.hpp"

namespace calbench::daemon {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace std::chrono_literals;

const fs::path source_dir = CALBENCH_SOURCE_DIR;

std::string slurp(const fs::path& p) { return base::read_file(p).value_or(""); }

const std::string quick_check = slurp(source_dir / "sequences" / "quick-check.json");

store::Asset meter_due(const std::string& due_date) {
  return {"DMM-7", "meter", "HP", "34401A", "MY123", "C-7", "2019-01-01", due_date, nullptr, ""};
}

store::Asset stage_due(const std::string& due_date) {
  return {"ST-1", "stage", "ACME", "RT-100", "7", "C-9", "2019-01-01", due_date, nullptr, ""};
}

class ManagerResumeRecords : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("calbench-manager-resume-records-" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "-" +
            std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    json bench = json::parse(slurp(source_dir / "config" / "sim-bench.json"));
    bench["name"] = "bench-a";
    bench["meters"][0]["asset"] = "DMM-7";
    bench["stages"][0]["asset"] = "ST-1";
    bench_text_ = bench.dump(2);
    bench_ = instruments::parse_bench_config(bench_text_, "bench.json");
  }
  void TearDown() override {
    manager_.reset();
    fs::remove_all(dir_);
  }

  // A new daemon on the same data directory (the previous one is gone first).
  Manager& start() {
    manager_.reset();
    auto io = std::make_unique<test::FakeBenchIo>(bench_);
    io_ = io.get();
    ManagerOptions options;
    options.data_dir = dir_ / "data";
    options.software_version = "test";
    options.bench_text = bench_text_;
    manager_ = std::make_unique<Manager>(bench_, options, std::move(io), events_);
    return *manager_;
  }
  store::RecordStore& records() {
    const auto s = manager_->record_store();
    EXPECT_NE(s, nullptr);
    return *s;
  }
  fs::path run_dir(const std::string& id) const { return dir_ / "data" / "runs" / id; }

  // Submits `body` and stops the daemon (SIGTERM) in the middle of the run's first position:
  // the run is interrupted, and the operator resumes it.
  std::string interrupted(const std::string& body) {
    io_->measure_gate.hold();
    const ApiResult r = manager_->submit(body);
    EXPECT_EQ(r.status, 201) << r.body.dump();
    EXPECT_TRUE(io_->measure_gate.wait_arrived(1));
    manager_->shut_down();
    io_->measure_gate.release();
    manager_->wait_idle();
    EXPECT_TRUE(manager_->store_writer().wait_caught_up(20s));
    const std::string id = r.body.value("id", "");
    EXPECT_EQ(manager_->run_status(id).body["state"], "interrupted");
    return id;
  }

  // Submits quick-check and copies the data directory while the run is at its third position:
  // the copy is what a daemon killed there leaves (no shutdown record, DATA/current-run).
  std::string crashed() {
    Manager& m = start();
    io_->measure_gate.hold();
    const ApiResult r = m.submit(quick_check);
    EXPECT_EQ(r.status, 201) << r.body.dump();
    io_->measure_gate.allow(2);
    EXPECT_TRUE(io_->measure_gate.wait_arrived(3));
    EXPECT_TRUE(m.store_writer().wait_caught_up(20s));
    fs::copy(dir_ / "data", dir_ / "crashed", fs::copy_options::recursive);
    m.shut_down();
    io_->measure_gate.release();
    m.wait_idle();
    manager_.reset();
    fs::remove_all(dir_ / "data");
    fs::rename(dir_ / "crashed", dir_ / "data");
    return r.body.value("id", "");
  }

  int resumed_records(const std::string& id) const {
    const std::string journal = slurp(run_dir(id) / "journal.jsonl");
    int count = 0;
    for (std::size_t at = journal.find("\"resumed\""); at != std::string::npos;
         at = journal.find("\"resumed\"", at + 1))
      ++count;
    return count;
  }

  fs::path dir_;
  std::string bench_text_;
  instruments::BenchConfig bench_;
  EventBus events_;
  test::FakeBenchIo* io_ = nullptr;
  std::unique_ptr<Manager> manager_;
};

TEST_F(ManagerResumeRecords, AnOperatorsResumeIsRefusedWhenAnAssetFellDueSinceTheRunBegan) {
  start();
  records().put_asset(meter_due("2999-01-01"));
  records().put_asset(stage_due("2999-01-01"));
  const std::string id = interrupted(quick_check);

  Manager& m = start();
  records().put_asset(meter_due("2020-01-01"));
  const ApiResult refused = m.control(id, "resume");
  EXPECT_EQ(refused.status, 409) << refused.body.dump();
  const std::string error = refused.body.value("error", "");
  EXPECT_NE(error.find("run " + id + " cannot be resumed"), std::string::npos) << error;
  ASSERT_EQ(refused.body["errors"].size(), 1u) << refused.body.dump();
  EXPECT_EQ(refused.body["errors"][0]["pointer"], "/meters/0/asset");
  const std::string reason = refused.body["errors"][0]["reason"];
  EXPECT_NE(reason.find("\"DMM-7\" of dmm-x was due for calibration on 2020-01-01"),
            std::string::npos)
      << reason;
  m.wait_idle();
  EXPECT_EQ(m.run_status(id).body["state"], "interrupted");
  EXPECT_EQ(resumed_records(id), 0) << "nothing of the run was resumed";

  // Calibrated again: the same resume goes through and the run completes.
  records().put_asset(meter_due("2999-06-30"));
  const ApiResult resumed = m.control(id, "resume");
  ASSERT_EQ(resumed.status, 202) << resumed.body.dump();
  m.wait_idle();
  EXPECT_EQ(m.run_status(id).body["state"], "completed");
  EXPECT_EQ(resumed_records(id), 1);
}

TEST_F(ManagerResumeRecords, TheRunsOwnOverrideAllowsTheResumeAndRunJsonShowsWhatFellDue) {
  start();
  records().put_asset(meter_due("2020-01-01"));
  records().put_asset(stage_due("2999-01-01"));
  json body = json::parse(quick_check);
  body["equipment_override"] = true;
  const std::string id = interrupted(body.dump());
  {
    const records::RunInfo info = records::read_run_info(run_dir(id) / "run.json");
    ASSERT_TRUE(info.equipment);
    EXPECT_EQ((*info.equipment)["override"], true);
    EXPECT_EQ((*info.equipment)["instruments"]["sweep"]["past_due"], false);
  }

  Manager& m = start();
  records().put_asset(stage_due("2021-03-01"));  // the stage fell due while the run waited
  const ApiResult resumed = m.control(id, "resume");
  ASSERT_EQ(resumed.status, 202) << resumed.body.dump();
  m.wait_idle();
  EXPECT_EQ(m.run_status(id).body["state"], "completed");
  const records::RunInfo info = records::read_run_info(run_dir(id) / "run.json");
  ASSERT_TRUE(info.equipment);
  EXPECT_EQ((*info.equipment)["override"], true);
  EXPECT_EQ((*info.equipment)["instruments"]["sweep"]["past_due"], true);
  EXPECT_EQ((*info.equipment)["instruments"]["sweep"]["due_date"], "2021-03-01");
  EXPECT_EQ((*info.equipment)["instruments"]["dmm-x"]["past_due"], true);
  EXPECT_TRUE(m.store_writer().wait_caught_up(20s));
  const auto stored = records().run("bench-a", id);
  ASSERT_TRUE(stored);
  EXPECT_TRUE(stored->equipment_override);
  bool stage_past_due = false;
  for (const auto& e : stored->equipment)
    if (e.instrument == "sweep") stage_past_due = e.past_due && e.due_date == "2021-03-01";
  EXPECT_TRUE(stage_past_due);
}

TEST_F(ManagerResumeRecords, TheAutomaticResumeAtStartUpChecksTheEquipmentToo) {
  start();
  records().put_asset(meter_due("2999-01-01"));
  records().put_asset(stage_due("2999-01-01"));
  manager_.reset();
  const std::string id = crashed();
  // While the daemon was down, the meter's due date was moved into the past.
  store::open_record_store((dir_ / "data" / "records.sqlite").string())
      ->put_asset(meter_due("2020-01-01"));

  Manager& m = start();
  const AutoResumeReport& report = m.auto_resume_report();
  EXPECT_EQ(report.run, id);
  EXPECT_FALSE(report.resumed);
  EXPECT_NE(report.reason.find("cannot be resumed"), std::string::npos) << report.reason;
  m.wait_idle();
  EXPECT_EQ(m.run_status(id).body["state"], "interrupted");
  EXPECT_EQ(resumed_records(id), 0);
}

}  // namespace
}  // namespace calbench::daemon
