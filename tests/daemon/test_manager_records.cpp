// The Manager and its record store (DATA/records.sqlite, a real SQLite file) against a fake
// bench: an unknown DUT refused at submission with its pointer, a DUT registered by the
// sequence, equipment past its due date refused unless overridden (the override in run.json,
// the store and the report), the run recorded at its end, the reconcile at start-up.
#include <gtest/gtest.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>

#include "calbench/base/files.hpp"
#include "calbench/records/run_info.hpp"
#include "calbench/store/record_store.hpp"
#include "engine/event_bus.hpp"
#include "engine/manager.hpp"
#include "fake_bench_io.hpp"
#include "run/store_sink.hpp"
#include "run/stored_run.hpp"

namespace calbench::daemon {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace std::chrono_literals;

const fs::path source_dir = CALBENCH_SOURCE_DIR;

std::string slurp(const fs::path& p) { return base::read_file(p).value_or(""); }

json quick_check() { return json::parse(slurp(source_dir / "sequences" / "quick-check.json")); }

class ManagerRecords : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("calbench-manager-records-" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "-" +
            std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    bench_json_ = json::parse(slurp(source_dir / "config" / "sim-bench.json"));
    bench_json_["name"] = "bench-a";
  }
  void TearDown() override {
    manager_.reset();
    fs::remove_all(dir_);
  }

  Manager& start() {
    manager_.reset();
    const std::string text = bench_json_.dump(2);
    bench_ = instruments::parse_bench_config(text, "bench.json");
    ManagerOptions options;
    options.data_dir = dir_ / "data";
    options.software_version = "test";
    options.bench_text = text;
    manager_ = std::make_unique<Manager>(bench_, options,
                                         std::make_unique<test::FakeBenchIo>(bench_), events_);
    return *manager_;
  }
  store::RecordStore& records() {
    const auto s = manager_->record_store();
    EXPECT_NE(s, nullptr);
    return *s;
  }
  fs::path run_dir(const std::string& id) const { return dir_ / "data" / "runs" / id; }
  // Submits and waits for the run's end and its record.
  std::string completed(const json& body) {
    const ApiResult r = manager_->submit(body.dump());
    EXPECT_EQ(r.status, 201) << r.body.dump();
    manager_->wait_idle();
    EXPECT_TRUE(manager_->store_writer().wait_caught_up(20s));
    return r.body.value("id", "");
  }

  fs::path dir_;
  json bench_json_;
  instruments::BenchConfig bench_;
  EventBus events_;
  std::unique_ptr<Manager> manager_;
};

TEST_F(ManagerRecords, TheDefaultStoreIsInTheDataDirectoryAndARunIsRecordedAtItsEnd) {
  Manager& m = start();
  ASSERT_NE(m.record_store(), nullptr);
  EXPECT_TRUE(fs::exists(dir_ / "data" / "records.sqlite"));
  const std::string id = completed(quick_check());
  const auto stored = records().run("bench-a", id);
  ASSERT_TRUE(stored);
  EXPECT_EQ(stored->state, "completed");
  EXPECT_EQ(stored->dut_serial, "");
  EXPECT_FALSE(stored->values.empty());
  EXPECT_EQ(*stored, stored_run_from_directory(run_dir(id), "x"));
  // No equipment was checked: run.json has no equipment key.
  EXPECT_FALSE(records::read_run_info(run_dir(id) / "run.json").equipment);
}

TEST_F(ManagerRecords, AnUnknownDutIsRefusedWithItsPointerAndNothingIsCreated) {
  Manager& m = start();
  json body = quick_check();
  body["metadata"]["dut"] = {{"serial", "SN-404"}};
  const ApiResult r = m.submit(body.dump());
  EXPECT_EQ(r.status, 400) << r.body.dump();
  EXPECT_EQ(r.body["error"], "unknown DUT");
  ASSERT_EQ(r.body["errors"].size(), 1u);
  EXPECT_EQ(r.body["errors"][0]["pointer"], "/metadata/dut/serial");
  const std::string reason = r.body["errors"][0]["reason"];
  EXPECT_NE(reason.find("\"SN-404\" is not in the record store"), std::string::npos) << reason;
  EXPECT_NE(reason.find("register"), std::string::npos) << reason;
  EXPECT_TRUE(fs::is_empty(dir_ / "data" / "runs"));
  EXPECT_FALSE(records().dut("SN-404"));
}

TEST_F(ManagerRecords, ASequenceThatAsksToRegisterItsDutAddsItAndTheRunIsItsOwn) {
  Manager& m = start();
  json body = quick_check();
  body["metadata"]["dut"] = {
      {"serial", "SN-1"},
      {"register", {{"manufacturer", "Analog Devices"}, {"model", "ADXL355"}, {"owner", "lab"}}}};
  const std::string id = completed(body);
  const auto dut = records().dut("SN-1");
  ASSERT_TRUE(dut);
  EXPECT_EQ(dut->manufacturer, "Analog Devices");
  EXPECT_EQ(dut->model, "ADXL355");
  ASSERT_EQ(records().runs_of("SN-1").size(), 1u);
  EXPECT_EQ(records().runs_of("SN-1")[0].run_id, id);
  // Known now: the next run names it without register, and is its second.
  body["metadata"]["dut"].erase("register");
  completed(body);
  (void)m;
  EXPECT_EQ(records().runs_of("SN-1").size(), 2u);
}

TEST_F(ManagerRecords, EquipmentPastItsDueDateIsRefusedUnlessOverriddenAndTheOverrideIsShown) {
  bench_json_["meters"][0]["asset"] = "DMM-7";
  bench_json_["stages"][0]["asset"] = "ST-1";
  Manager& m = start();
  // Unknown assets first.
  ApiResult r = m.submit(quick_check().dump());
  EXPECT_EQ(r.status, 400) << r.body.dump();
  ASSERT_EQ(r.body["errors"].size(), 2u) << r.body.dump();
  EXPECT_EQ(r.body["errors"][0]["pointer"], "/stages/0/asset");
  EXPECT_EQ(r.body["errors"][0]["source"], "bench.json");
  EXPECT_NE(r.body["errors"][1]["reason"].get<std::string>().find("\"DMM-7\" of dmm-x is not"),
            std::string::npos);

  store::Asset meter{"DMM-7", "meter", "HP", "34401A", "MY123", "C-2020-1", "2019-01-01",
                     "2020-01-01", nullptr, ""};
  store::Asset stage{"ST-1", "stage", "ACME", "RT-100", "7", "C-9", "2026-01-01", "2999-01-01",
                     nullptr, ""};
  records().put_asset(meter);
  records().put_asset(stage);
  r = m.submit(quick_check().dump());
  EXPECT_EQ(r.status, 400) << r.body.dump();
  ASSERT_EQ(r.body["errors"].size(), 1u) << r.body.dump();
  EXPECT_EQ(r.body["errors"][0]["pointer"], "/meters/0/asset");
  const std::string reason = r.body["errors"][0]["reason"];
  EXPECT_NE(reason.find("was due for calibration on 2020-01-01 (certificate C-2020-1)"),
            std::string::npos)
      << reason;
  EXPECT_NE(reason.find("equipment_override"), std::string::npos) << reason;
  EXPECT_TRUE(fs::is_empty(dir_ / "data" / "runs"));

  // The client's override.
  json body = quick_check();
  body["equipment_override"] = "yes";
  EXPECT_EQ(m.submit(body.dump()).status, 400);
  body["equipment_override"] = true;
  const std::string id = completed(body);
  const records::RunInfo info = records::read_run_info(run_dir(id) / "run.json");
  ASSERT_TRUE(info.equipment);
  EXPECT_EQ((*info.equipment)["override"], true);
  EXPECT_EQ((*info.equipment)["instruments"]["dmm-x"]["past_due"], true);
  EXPECT_EQ((*info.equipment)["instruments"]["sweep"]["past_due"], false);
  EXPECT_FALSE(info.sequence->contains("equipment_override"));  // the request's, not the sequence's
  const auto stored = records().run("bench-a", id);
  ASSERT_TRUE(stored);
  EXPECT_TRUE(stored->equipment_override);
  bool meter_past_due = false;
  for (const auto& e : stored->equipment)
    if (e.instrument == "dmm-x") meter_past_due = e.past_due && e.due_date == "2020-01-01";
  EXPECT_TRUE(meter_past_due);
  EXPECT_NE(slurp(run_dir(id) / "report.html").find("equipment override"), std::string::npos);

  // The sequence's override.
  json own = quick_check();
  own["metadata"]["equipment_override"] = true;
  const std::string second = completed(own);
  EXPECT_TRUE(records().run("bench-a", second)->equipment_override);

  // In calibration again: no override needed, none recorded.
  meter.due_date = "2999-12-31";
  records().put_asset(meter);
  const std::string third = completed(quick_check());
  EXPECT_FALSE(records().run("bench-a", third)->equipment_override);
  EXPECT_EQ(slurp(run_dir(third) / "report.html").find("equipment override"), std::string::npos);
}

TEST_F(ManagerRecords, AtStartUpEveryRunTheStoreMissesOrHoldsStaleIsRecorded) {
  start();
  const std::string first = completed(quick_check());
  const std::string second = completed(quick_check());
  // As a kill -9 between the journal and the store leaves it: one run missing, one stale.
  manager_.reset();
  {
    const auto s = store::open_record_store((dir_ / "data" / "records.sqlite").string());
    s->forget_runs("bench-a");
    store::StoredRun stale = stored_run_from_directory(run_dir(second), "x");
    stale.state = "running";
    stale.ended_utc = "";
    s->record_run(stale);
  }
  start();
  ASSERT_TRUE(manager_->store_writer().wait_caught_up(20s));
  for (const std::string& id : {first, second})
    EXPECT_EQ(*records().run("bench-a", id), stored_run_from_directory(run_dir(id), "x")) << id;
}

TEST_F(ManagerRecords, AStoreThatCannotBeReachedRefusesARunNamingADutWith503) {
  bench_json_["store"] = "postgresql:host=/tmp/calbench-no-server-" + std::to_string(::getpid()) +
                        " port=1";
  const std::string text = bench_json_.dump(2);
  bench_ = instruments::parse_bench_config(text, "bench.json");
  ManagerOptions options;
  options.data_dir = dir_ / "data";
  options.bench_text = text;
  options.store_location = *bench_.store;
  manager_ = std::make_unique<Manager>(bench_, options,
                                       std::make_unique<test::FakeBenchIo>(bench_), events_);
  EXPECT_EQ(manager_->record_store(), nullptr);
  json body = quick_check();
  body["metadata"]["dut"] = {{"serial", "SN-1"}};
  const ApiResult r = manager_->submit(body.dump());
  EXPECT_EQ(r.status, 503) << r.body.dump();
  EXPECT_NE(r.body["error"].get<std::string>().find("cannot be reached to check the DUT"),
            std::string::npos);
  // A run that needs nothing of the store goes on without it.
  const ApiResult plain = manager_->submit(quick_check().dump());
  EXPECT_EQ(plain.status, 201) << plain.body.dump();
  manager_->wait_idle();
  EXPECT_EQ(manager_->store_writer().counts().pending, 1u);
}

}  // namespace
}  // namespace calbench::daemon
