// The record store's side of the daemon: a StoredRun from a run directory (every model's values
// with u, U and k; the equipment; a replay changes nothing), the RunStoreWriter on a real SQLite
// store (recorded once, a change recorded again, a database away caught up later), the
// StoreSink in a run's recorder, and the store's locations.
#include <gtest/gtest.h>
#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <fstream>
#include <mutex>

#include "calbench/base/files.hpp"
#include "calbench/records/run_info.hpp"
#include "run/store_sink.hpp"
#include "run/stored_run.hpp"

namespace calbench::daemon {
namespace {

namespace fs = std::filesystem;
using nlohmann::json;
using namespace std::chrono_literals;

const fs::path source_dir = CALBENCH_SOURCE_DIR;

void spit(const fs::path& p, const std::string& text) {
  std::ofstream(p, std::ios::binary | std::ios::trunc) << text;
}

const store::CalibratedValue* find_value(const std::vector<store::CalibratedValue>& values,
                                         const std::string& model, const std::string& axis,
                                         const std::string& quantity) {
  for (const auto& v : values)
    if (v.model == model && v.axis == axis && v.quantity == quantity) return &v;
  return nullptr;
}

// A calibration.json as calbenchd writes it, small: the paper and the tumble with its budget on
// X, the matrix and the norm of the whole sensor.
json small_calibration() {
  return json::parse(R"({
    "schema": "calbench.calibration/1",
    "axes": {"X": {
      "positions": 36, "readings": 180,
      "paper": {"additive_v": 8.58, "multiplicative_v_per_g": 1.58},
      "tumble": {
        "bias_v": 8.579, "scale_factor_v_per_g": 1.5801, "misalignment_o_rad": null,
        "degrees_of_freedom": 29, "residual_rms_v": 3.5e-5,
        "pendulous_direction": [0, 0, 1], "residuals": [{"angle_deg": 0, "residual_v": 1e-5}],
        "uncertainty": {"bias_v": 1.1e-5, "scale_factor_v_per_g": 2.9e-5},
        "uncertainty_budget": {
          "bias_v": {"value": 8.579, "combined": 1.7e-4, "U": 2.9e-4, "k": 1.69},
          "scale_factor_v_per_m_s2": {"value": 0.1611, "combined": 5.5e-6, "U": 1.1e-5,
                                      "k": 1.98},
          "gravity_source": "standard gravity assumed"}}}},
    "matrix": {"positions": 108, "offset_v": [8.5, 8.4, 8.6],
               "sensitivity_v_per_g": [[1.58, 0.004, -0.003], [-0.001, 1.62, 0.002],
                                       [0.003, -0.002, 1.66]],
               "uncertainty": {"offset_v": [9e-5, 7e-5, 6e-5],
                               "sensitivity_v_per_g": [[2e-4, 2e-4, 1e-4], [2e-4, 2e-4, 1e-4],
                                                       [2e-4, 2e-4, 1e-4]]},
               "lack_of_fit": {"p_value": 0.0, "rejected": true}},
    "matrix_extended": {"second_order": [{"channel": "u_y", "term": "f_x f_y",
                                          "coefficient_v_per_g2": 3e-5,
                                          "uncertainty_v_per_g2": 3.2e-5}]},
    "norm": {"iterations": 6, "misalignment_rad": {"yz": 0.002}, "scale_per_g": [1.58, 1.62, 1.66]},
    "three_axis_model": {"trusted": "matrix_extended", "reason": "..."}
  })");
}

TEST(CalibratedValues, EveryModelsValuesWithTheirUncertaintiesAndNoCounts) {
  const auto values = calibrated_values(small_calibration());
  const auto* additive = find_value(values, "paper", "X", "additive_v");
  ASSERT_NE(additive, nullptr);
  EXPECT_EQ(additive->value, 8.58);
  EXPECT_FALSE(additive->u || additive->expanded_u || additive->k);
  // The budget's combined u, its U and k, where the model has a budget for the value.
  const auto* bias = find_value(values, "tumble", "X", "bias_v");
  ASSERT_NE(bias, nullptr);
  EXPECT_EQ(bias->u, 1.7e-4);
  EXPECT_EQ(bias->expanded_u, 2.9e-4);
  EXPECT_EQ(bias->k, 1.69);
  // The fit's u where there is no budget.
  const auto* scale = find_value(values, "tumble", "X", "scale_factor_v_per_g");
  ASSERT_NE(scale, nullptr);
  EXPECT_EQ(scale->u, 2.9e-5);
  EXPECT_FALSE(scale->expanded_u);
  // A budgeted quantity that is no value of the model's own.
  const auto* per_m_s2 = find_value(values, "tumble", "X", "scale_factor_v_per_m_s2");
  ASSERT_NE(per_m_s2, nullptr);
  EXPECT_EQ(per_m_s2->value, 0.1611);
  EXPECT_EQ(per_m_s2->expanded_u, 1.1e-5);
  // Vectors by axis, a matrix's elements by row axis and column.
  const auto* offset_y = find_value(values, "matrix", "Y", "offset_v");
  ASSERT_NE(offset_y, nullptr);
  EXPECT_EQ(offset_y->value, 8.4);
  EXPECT_EQ(offset_y->u, 7e-5);
  const auto* cross = find_value(values, "matrix", "X", "sensitivity_v_per_g/Y");
  ASSERT_NE(cross, nullptr);
  EXPECT_EQ(cross->value, 0.004);
  EXPECT_EQ(cross->u, 2e-4);
  const auto* second = find_value(values, "extended_matrix", "Y", "coefficient_v_per_g2/f_x f_y");
  ASSERT_NE(second, nullptr);
  EXPECT_EQ(second->u, 3.2e-5);
  EXPECT_NE(find_value(values, "norm", "", "misalignment_rad/yz"), nullptr);
  EXPECT_NE(find_value(values, "norm", "Z", "scale_per_g"), nullptr);
  // No counts, diagnostics, residuals or nulls.
  for (const auto& v : values) {
    EXPECT_EQ(v.quantity.find("positions"), std::string::npos) << v.quantity;
    EXPECT_EQ(v.quantity.find("degrees_of_freedom"), std::string::npos) << v.quantity;
    EXPECT_EQ(v.quantity.find("iterations"), std::string::npos) << v.quantity;
    EXPECT_EQ(v.quantity.find("lack_of_fit"), std::string::npos) << v.quantity;
    EXPECT_EQ(v.quantity.find("pendulous"), std::string::npos) << v.quantity;
    EXPECT_NE(v.quantity, "misalignment_o_rad");
  }
  EXPECT_EQ(find_value(values, "three_axis_model", "", "trusted"), nullptr);
}

TEST(CalibratedValues, ARealRunsCalibrationHasEveryModel) {
  const auto text = base::read_file(source_dir / "tests/daemon/data/legacy-run/calibration.json");
  ASSERT_TRUE(text);
  const auto values = calibrated_values(json::parse(*text));
  std::set<std::string> models;
  for (const auto& v : values) models.insert(v.model);
  EXPECT_TRUE(models.count("paper"));
  EXPECT_TRUE(models.count("tumble"));
  for (const auto& v : values) EXPECT_TRUE(std::isfinite(v.value)) << v.model << v.quantity;
}

TEST(Sha256, KnownDigests) {
  EXPECT_EQ(sha256_hex("abc"), "ba7816bf8f01cfea414140de5dae2223b00361a396177a9cb410ff61f20015ad");
  EXPECT_EQ(sha256_hex(""), "e3b0c44298fc1c149afbf4c8996fb92427ae41e4649b934ca495991b7852b855");
}

TEST(StoreLocation, DefaultRelativeAndSecretsHidden) {
  EXPECT_EQ(store_location_for("", "/var/lib/calbench"), "/var/lib/calbench/records.sqlite");
  EXPECT_EQ(store_location_for("lab.sqlite", "/d"), "/d/lab.sqlite");
  EXPECT_EQ(store_location_for("sqlite:x/lab.sqlite", "/d"), "sqlite:/d/x/lab.sqlite");
  EXPECT_EQ(store_location_for("/abs/lab.sqlite", "/d"), "/abs/lab.sqlite");
  EXPECT_EQ(store_location_for("postgresql://h/db", "/d"), "postgresql://h/db");
  EXPECT_EQ(store_location_for("mysql://h/db", "/d"), "mysql://h/db");
  EXPECT_EQ(store_location_shown("postgresql://bench:s3cret@db.lab/records"),
            "postgresql://bench@db.lab/records");
  EXPECT_EQ(store_location_shown("postgresql:host=db password=s3cret dbname=r"),
            "postgresql:host=db password=... dbname=r");
  EXPECT_EQ(store_location_shown("postgresql://db/r?password=s3cret&sslmode=require"),
            "postgresql://db/r?password=...&sslmode=require");
  // A query's keys as libpq reads them: percent-decoded, sslpassword as well.
  EXPECT_EQ(store_location_shown("postgresql://db/r?sslmode=require&pass%77ord=s3cret"),
            "postgresql://db/r?sslmode=require&pass%77ord=...");
  EXPECT_EQ(store_location_shown("postgres://db/r?%50ASSWORD=s3cret&sslpassword=k3y"),
            "postgres://db/r?%50ASSWORD=...&sslpassword=...");
  EXPECT_EQ(store_location_shown("postgresql://db/r?passwords=none&x=%zz"),
            "postgresql://db/r?passwords=none&x=%zz");
}

// A run directory as calbenchd leaves it.
class RunDirectory : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("calbench-store-sink-" +
            std::string(::testing::UnitTest::GetInstance()->current_test_info()->name()) + "-" +
            std::to_string(::getpid()));
    fs::remove_all(dir_);
    fs::create_directories(dir_ / "runs" / "20261224T100000Z-0001");
  }
  void TearDown() override { fs::remove_all(dir_); }

  fs::path run_path() const { return dir_ / "runs" / "20261224T100000Z-0001"; }

  records::RunInfo info(const std::string& state, const std::string& dut = "") const {
    records::RunInfo i;
    i.id = "20261224T100000Z-0001";
    i.state = state;
    i.started = "2026-12-24T10:00:00.000000Z";
    if (state != "running") i.ended = "2026-12-24T10:05:00.000000Z";
    json sequence{{"name", "quick check"}, {"metadata", {{"sensor_serial", "paper"}}}};
    if (!dut.empty()) sequence["metadata"]["dut"] = {{"serial", dut}};
    i.sequence = sequence;
    i.bench = json::parse(R"({"name": "bench-a",
      "stages": [{"name": "sweep", "asset": "ST-1"}],
      "meters": [{"name": "dmm-x", "asset": "DMM-7"}, {"name": "dmm-y"}]})");
    i.instruments = {{"dmm-x", "HEWLETT-PACKARD,34401A,MY123,11-5-2"}, {"sweep", "stage 'sweep'"}};
    i.equipment = json::parse(R"({"checked_on": "2026-12-24", "override": true, "instruments": {
      "dmm-x": {"asset": "DMM-7", "due_date": "2026-12-01", "past_due": true},
      "sweep": {"asset": "ST-1", "due_date": "2027-03-01", "past_due": false}}})");
    return i;
  }
  void write(const records::RunInfo& i, bool with_calibration = true) const {
    records::write_run_info(run_path() / "run.json", i);
    if (with_calibration) spit(run_path() / "calibration.json", small_calibration().dump(2) + "\n");
  }

  fs::path dir_;
};

TEST_F(RunDirectory, AStoredRunHoldsTheRunItsEquipmentAndItsValuesAndIsTheSameReadTwice) {
  write(info("completed", "SN-1"));
  const store::StoredRun run = stored_run_from_directory(run_path(), "host");
  EXPECT_EQ(run.bench_id, "bench-a");
  EXPECT_EQ(run.run_id, "20261224T100000Z-0001");
  EXPECT_EQ(run.dut_serial, "SN-1");
  EXPECT_EQ(run.state, "completed");
  EXPECT_EQ(run.sequence_name, "quick check");
  EXPECT_EQ(run.started_utc, "2026-12-24T10:00:00.000000Z");
  EXPECT_EQ(run.ended_utc, "2026-12-24T10:05:00.000000Z");
  EXPECT_TRUE(run.equipment_override);
  ASSERT_EQ(run.equipment.size(), 3u);
  EXPECT_EQ(run.equipment[0],
            (store::RunEquipment{"sweep", "ST-1", "stage 'sweep'", "2027-03-01", false}));
  EXPECT_EQ(run.equipment[1],
            (store::RunEquipment{"dmm-x", "DMM-7", "HEWLETT-PACKARD,34401A,MY123,11-5-2",
                                 "2026-12-01", true}));
  EXPECT_EQ(run.equipment[2], (store::RunEquipment{"dmm-y", "", "", "", false}));
  EXPECT_EQ(run.values, calibrated_values(small_calibration()));
  EXPECT_EQ(run.calibration_sha256, sha256_hex(*base::read_file(run_path() / "calibration.json")));
  EXPECT_EQ(stored_run_from_directory(run_path(), "host"), run);
}

TEST_F(RunDirectory, ARunWithoutCalibrationOrBenchNameAndAQueuedRun) {
  records::RunInfo i = info("aborted");
  i.bench = json::parse(R"({"stages": [], "meters": []})");
  write(i, false);
  const store::StoredRun run = stored_run_from_directory(run_path(), "lab-host");
  EXPECT_EQ(run.bench_id, "lab-host");
  EXPECT_TRUE(run.values.empty());
  EXPECT_EQ(run.calibration_sha256, "");
  EXPECT_TRUE(recordable_run_directory(run_path()));
  i.state = "queued";
  i.started = "";
  write(i, false);
  EXPECT_FALSE(recordable_run_directory(run_path()));
  EXPECT_FALSE(recordable_run_directory(dir_ / "runs" / "none"));
}

TEST_F(RunDirectory, AMalformedCalibrationIsAnErrorNamingTheFile) {
  write(info("completed"), false);
  spit(run_path() / "calibration.json", "{\"axes\": ");
  try {
    stored_run_from_directory(run_path(), "host");
    FAIL() << "no error";
  } catch (const StoredRunError& e) {
    EXPECT_NE(std::string(e.what()).find("calibration.json:1:"), std::string::npos) << e.what();
  }
}

// A store in front of a real SQLite store that does not answer while `away` is set, as a
// database server that is stopped.
class AwayStore : public store::RecordStore {
 public:
  AwayStore(std::shared_ptr<store::RecordStore> real, std::shared_ptr<std::atomic<bool>> away)
      : real_(std::move(real)), away_(std::move(away)) {}
  std::string location() const override { return real_->location(); }
  bool record_run(const store::StoredRun& run) override {
    check();
    return real_->record_run(run);
  }
  std::optional<store::StoredRun> run(std::string_view b, std::string_view r) const override {
    check();
    return real_->run(b, r);
  }
  std::vector<std::string> run_ids(std::string_view b) const override { return real_->run_ids(b); }
  std::vector<store::StoredRun> runs_of(std::string_view s) const override {
    return real_->runs_of(s);
  }
  void forget_runs(std::string_view b) override { real_->forget_runs(b); }
  store::Dut add_dut(const store::Dut& d) override { return real_->add_dut(d); }
  std::optional<store::Dut> dut(std::string_view s) const override { return real_->dut(s); }
  std::vector<store::Dut> duts() const override { return real_->duts(); }
  void put_asset(const store::Asset& a) override { real_->put_asset(a); }
  std::optional<store::Asset> asset(std::string_view n) const override { return real_->asset(n); }
  std::vector<store::Asset> assets() const override { return real_->assets(); }
  store::Certificate issue_certificate(std::string_view b, std::string_view r,
                                       std::string_view s) override {
    return real_->issue_certificate(b, r, s);
  }
  store::Certificate reissue_certificate(std::string_view n, std::string_view s,
                                         std::string_view r) override {
    return real_->reissue_certificate(n, s, r);
  }
  std::vector<store::Certificate> certificate(std::string_view n) const override {
    return real_->certificate(n);
  }
  std::vector<store::Certificate> certificates_of(std::string_view b,
                                                  std::string_view r) const override {
    return real_->certificates_of(b, r);
  }

 private:
  void check() const {
    if (*away_)
      throw store::StoreError(store::StoreError::Kind::unreachable, "the server does not answer");
  }
  std::shared_ptr<store::RecordStore> real_;
  std::shared_ptr<std::atomic<bool>> away_;
};

class Writer : public RunDirectory {
 protected:
  std::unique_ptr<RunStoreWriter> make_writer(StoreWriterOptions options = {}) {
    const std::string location = (dir_ / "records.sqlite").string();
    real_ = store::open_record_store(location);
    return std::make_unique<RunStoreWriter>(
        location,
        [this]() -> std::unique_ptr<store::RecordStore> {
          ++opens_;
          if (*away_)
            throw store::StoreError(store::StoreError::Kind::unreachable, "connection refused");
          return std::make_unique<AwayStore>(real_, away_);
        },
        "host",
        [this](LogLevel level, const std::string& line) {
          std::lock_guard lock(log_mutex_);
          if (level >= LogLevel::warning) log_ += line + "\n";
        },
        options);
  }
  std::string log() {
    std::lock_guard lock(log_mutex_);
    return log_;
  }

  std::shared_ptr<store::RecordStore> real_;
  std::shared_ptr<std::atomic<bool>> away_ = std::make_shared<std::atomic<bool>>(false);
  std::atomic<int> opens_{0};
  std::mutex log_mutex_;
  std::string log_;
};

TEST_F(Writer, ARunIsRecordedOnceAndAChangeIsRecordedAgain) {
  write(info("running"));
  auto writer = make_writer();
  writer->record(run_path());
  ASSERT_TRUE(writer->wait_caught_up(10s));
  EXPECT_EQ(real_->run("bench-a", "20261224T100000Z-0001")->state, "running");
  writer->record(run_path());  // a replay
  ASSERT_TRUE(writer->wait_caught_up(10s));
  EXPECT_EQ(writer->counts().recorded, 1u);
  EXPECT_EQ(writer->counts().unchanged, 1u);
  write(info("completed"));
  StoreSink sink(std::shared_ptr<RunStoreWriter>(std::move(writer)), run_path());
  sink.ended(RunEnding{});
  // The sink holds the writer: its destruction waits for what is queued.
  std::this_thread::sleep_for(10ms);
  for (int i = 0; i < 500 && real_->run("bench-a", "20261224T100000Z-0001")->state != "completed";
       ++i)
    std::this_thread::sleep_for(10ms);
  const auto stored = real_->run("bench-a", "20261224T100000Z-0001");
  EXPECT_EQ(*stored, stored_run_from_directory(run_path(), "host"));
  EXPECT_EQ(log(), "");
}

TEST_F(Writer, ADatabaseAwayNeitherBlocksNorLosesARunAndTheStoreCatchesUp) {
  *away_ = true;
  StoreWriterOptions options;
  options.first_backoff_s = 0.01;
  options.max_backoff_s = 0.05;
  write(info("completed"));
  auto writer = make_writer(options);  // the first open fails: logged, not thrown
  EXPECT_EQ(writer->store(), nullptr);
  const auto before = std::chrono::steady_clock::now();
  writer->record(run_path());
  EXPECT_LT(std::chrono::steady_clock::now() - before, 50ms);
  EXPECT_FALSE(writer->wait_caught_up(300ms));
  EXPECT_GT(opens_.load(), 2);  // tried again and again
  EXPECT_FALSE(real_->run("bench-a", "20261224T100000Z-0001"));
  EXPECT_NE(log().find("cannot be used: connection refused; runs go on"), std::string::npos)
      << log();
  *away_ = false;
  ASSERT_TRUE(writer->wait_caught_up(10s));
  EXPECT_NE(writer->store(), nullptr);
  EXPECT_EQ(*real_->run("bench-a", "20261224T100000Z-0001"),
            stored_run_from_directory(run_path(), "host"));

  // Away in the middle of a call: the run waits, the connection is opened afresh.
  *away_ = true;
  records::RunInfo changed = info("completed");
  changed.state = "failed";
  write(changed);
  const int opened = opens_.load();
  writer->record(run_path());
  EXPECT_FALSE(writer->wait_caught_up(200ms));
  *away_ = false;
  ASSERT_TRUE(writer->wait_caught_up(10s));
  EXPECT_GT(opens_.load(), opened);
  EXPECT_EQ(writer->counts().recorded, 2u);
  EXPECT_EQ(writer->counts().failed, 0u);
}

TEST_F(Writer, ARunTheStoreRefusesIsLoggedAndDroppedAndTheOthersGoOn) {
  write(info("completed", "SN-UNKNOWN"));
  auto writer = make_writer();
  writer->record(run_path());
  fs::create_directories(dir_ / "runs" / "20261224T100001Z-0002");
  records::RunInfo other = info("completed");
  other.id = "20261224T100001Z-0002";
  records::write_run_info(dir_ / "runs" / "20261224T100001Z-0002" / "run.json", other);
  writer->record(dir_ / "runs" / "20261224T100001Z-0002");
  ASSERT_TRUE(writer->wait_caught_up(10s));
  EXPECT_EQ(writer->counts().failed, 1u);
  EXPECT_EQ(writer->counts().recorded, 1u);
  EXPECT_NE(log().find("run 20261224T100000Z-0001 not recorded"), std::string::npos) << log();
  EXPECT_NE(log().find("SN-UNKNOWN"), std::string::npos) << log();
}

TEST_F(Writer, ReconcileRecordsEveryStartedRunAndNoQueuedOne) {
  write(info("completed"));
  fs::create_directories(dir_ / "runs" / "20261224T100001Z-0002");
  records::RunInfo queued = info("queued");
  queued.id = "20261224T100001Z-0002";
  queued.started = "";
  records::write_run_info(dir_ / "runs" / "20261224T100001Z-0002" / "run.json", queued);
  auto writer = make_writer();
  writer->reconcile(dir_ / "runs");
  ASSERT_TRUE(writer->wait_caught_up(10s));
  EXPECT_EQ(real_->run_ids("bench-a"), std::vector<std::string>{"20261224T100000Z-0001"});
}

TEST(StoreWriterOpen, AMalformedLocationIsThrownAtOnce) {
  const fs::path dir =
      fs::temp_directory_path() / ("calbench-store-bad-" + std::to_string(getpid()));
  try {
    open_store_writer("mysql://bench:pw@db/records", dir, "b", 1);
    ADD_FAILURE() << "no error";
  } catch (const store::StoreError& e) {
    EXPECT_EQ(e.kind(), store::StoreError::Kind::bad_location);
    EXPECT_NE(std::string(e.what()).find("'mysql'"), std::string::npos) << e.what();
    EXPECT_EQ(std::string(e.what()).find("pw"), std::string::npos) << e.what();
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace calbench::daemon
