// One suite, run against both backends (SQLite and a private PostgreSQL 15): the contract of
// store/include/calbench/store/record_store.hpp.
#include <gtest/gtest.h>

#include <regex>
#include <set>
#include <thread>

#include "calbench/base/child_process.hpp"
#include "calbench/store/record_store.hpp"
#include "store_backends.hpp"

namespace calbench::store {
namespace {

using testing::PostgresBackend;
using testing::SqliteBackend;

StoredRun sample_run(const std::string& bench_id, const std::string& run_id,
                     const std::string& dut_serial, const std::string& ended_utc) {
  StoredRun run;
  run.bench_id = bench_id;
  run.run_id = run_id;
  run.dut_serial = dut_serial;
  run.state = "completed";
  run.sequence_name = "quick-check";
  run.started_utc = "2026-12-24T10:00:00Z";
  run.ended_utc = ended_utc;
  run.equipment = {{"dmm-x", "A-0001", "HEWLETT-PACKARD,34401A,0,11-5-2", "2027-06-30", false},
                   {"sweep", "", "", "", false}};
  run.values = {{"tumble", "X", "bias_v", 2.5000000000000004, 1.2e-5, 2.4e-5, 2.0},
                {"tumble", "X", "scale_v_per_g", 0.30000000000000004, 3e-300, std::nullopt, 2.0},
                {"paper", "", "norm_rms_g", -1.0e-12, std::nullopt, std::nullopt, std::nullopt}};
  run.conditions = {{"temperature_c", {{"min", 21.5}, {"max", 22.25}}}};
  run.calibration_sha256 = std::string(64, 'a');
  return run;
}

Dut sample_dut(const std::string& serial) {
  return Dut{serial, "Analog Devices", "ADXL355", "metrology", "ACME GmbH", "notes\nline 2", ""};
}

template <typename Backend>
class RecordStoreTest : public ::testing::Test {
 protected:
  std::unique_ptr<RecordStore> open() { return open_record_store(location_); }
  const std::string location_ = Backend::fresh_location();
};

struct BackendNames {
  template <typename Backend>
  static std::string GetName(int) {
    return Backend::kName;
  }
};

using Backends = ::testing::Types<SqliteBackend, PostgresBackend>;
TYPED_TEST_SUITE(RecordStoreTest, Backends, BackendNames);

template <typename Call>
StoreError::Kind kind_of_failure(Call&& call, std::string* message = nullptr) {
  try {
    call();
  } catch (const StoreError& error) {
    if (message != nullptr) *message = error.what();
    return error.kind();
  }
  ADD_FAILURE() << "no StoreError";
  return StoreError::Kind::invalid;
}

TYPED_TEST(RecordStoreTest, record_run_is_idempotent_and_a_change_is_recorded) {
  const auto store = this->open();
  store->add_dut(sample_dut("SN-1"));
  const StoredRun run = sample_run("bench-a", "run-1", "SN-1", "2026-12-24T11:00:00Z");
  EXPECT_TRUE(store->record_run(run));
  EXPECT_FALSE(store->record_run(run));
  EXPECT_FALSE(open_record_store(this->location_)->record_run(run));  // another connection
  ASSERT_TRUE(store->run("bench-a", "run-1").has_value());
  EXPECT_EQ(*store->run("bench-a", "run-1"), run);

  StoredRun changed = run;
  changed.values[1].value = 0.30000000000000010;
  changed.values.push_back({"norm", "", "g_local", 9.80665, 1e-6, 2e-6, 2});
  changed.equipment.pop_back();
  changed.conditions = nullptr;
  EXPECT_TRUE(store->record_run(changed));
  EXPECT_EQ(*store->run("bench-a", "run-1"), changed);
  // The values' table for SQL users holds the same values, one row each.
  EXPECT_EQ(testing::query_text(this->location_, "SELECT COUNT(*) FROM run_values"), "4");
  EXPECT_EQ(testing::query_text(this->location_,
                                "SELECT value FROM run_values WHERE quantity = 'g_local'"),
            "9.80665");
  EXPECT_EQ(testing::query_text(this->location_, "SELECT COUNT(*) FROM run_equipment"), "1");
  EXPECT_FALSE(store->record_run(changed));
  EXPECT_EQ(store->run_ids("bench-a"), std::vector<std::string>{"run-1"});
  EXPECT_FALSE(store->run("bench-a", "run-2").has_value());
  EXPECT_FALSE(store->run("bench-b", "run-1").has_value());
}

TYPED_TEST(RecordStoreTest, a_run_without_dut_is_recorded) {
  const auto store = this->open();
  StoredRun run = sample_run("bench-a", "run-1", "", "2026-12-24T11:00:00Z");
  run.values.clear();
  run.equipment.clear();
  EXPECT_TRUE(store->record_run(run));
  EXPECT_EQ(*store->run("bench-a", "run-1"), run);
}

TYPED_TEST(RecordStoreTest, a_run_naming_an_unknown_dut_is_refused_and_nothing_is_written) {
  const auto store = this->open();
  std::string message;
  EXPECT_EQ(
      kind_of_failure(
          [&] { store->record_run(sample_run("bench-a", "run-1", "SN-404", "2026-12-24T11:00Z")); },
          &message),
      StoreError::Kind::not_found);
  EXPECT_NE(message.find("SN-404"), std::string::npos) << message;
  EXPECT_NE(message.find("run-1"), std::string::npos) << message;
  EXPECT_FALSE(store->run("bench-a", "run-1").has_value());
  EXPECT_TRUE(store->run_ids("bench-a").empty());
}

TYPED_TEST(RecordStoreTest, an_invalid_run_is_refused_naming_the_field) {
  const auto store = this->open();
  StoredRun run = sample_run("bench-a", "run-1", "", "2026-12-24T11:00:00Z");
  run.values[2].quantity = "";
  std::string message;
  EXPECT_EQ(kind_of_failure([&] { store->record_run(run); }, &message), StoreError::Kind::invalid);
  EXPECT_NE(message.find("values[2]"), std::string::npos) << message;
  run = sample_run("", "run-1", "", "2026-12-24T11:00:00Z");
  EXPECT_EQ(kind_of_failure([&] { store->record_run(run); }, &message), StoreError::Kind::invalid);
  EXPECT_NE(message.find("bench_id"), std::string::npos) << message;
}

TYPED_TEST(RecordStoreTest, duts_are_added_once_and_listed_by_serial) {
  const auto store = this->open();
  const Dut added = store->add_dut(sample_dut("SN-B"));
  EXPECT_FALSE(added.registered_utc.empty());
  EXPECT_EQ(added.registered_utc.size(), 20u) << added.registered_utc;
  store->add_dut(sample_dut("SN-A"));
  store->add_dut(sample_dut("sn-c"));
  std::string message;
  Dut again = sample_dut("SN-B");
  again.model = "other";
  EXPECT_EQ(kind_of_failure([&] { store->add_dut(again); }, &message), StoreError::Kind::duplicate);
  EXPECT_NE(message.find("SN-B"), std::string::npos) << message;
  ASSERT_TRUE(store->dut("SN-B").has_value());
  EXPECT_EQ(*store->dut("SN-B"), added);
  EXPECT_FALSE(store->dut("SN-Z").has_value());
  std::vector<std::string> serials;
  for (const Dut& dut : store->duts()) serials.push_back(dut.serial);
  EXPECT_EQ(serials, (std::vector<std::string>{"SN-A", "SN-B", "sn-c"}));
  EXPECT_EQ(kind_of_failure([&] { store->add_dut(sample_dut("")); }), StoreError::Kind::invalid);
}

TYPED_TEST(RecordStoreTest, assets_are_put_and_replaced_by_number) {
  const auto store = this->open();
  Asset meter{"A-0002",
              "meter",
              "Keysight",
              "34401A",
              "MY123",
              "CAL-77",
              "2026-01-10",
              "2027-01-10",
              {{"source", "CAL-77"}, {"terms", {{"dcv_ppm", 35.5}}}},
              ""};
  const Asset stage{"A-0001", "stage",      "Acme",       "RT-1",  "S9",
                    "CAL-1",  "2026-02-01", "2027-02-01", nullptr, "rotary"};
  store->put_asset(meter);
  store->put_asset(stage);
  EXPECT_EQ(*store->asset("A-0002"), meter);
  meter.due_date = "2028-01-10";
  meter.stated_uncertainty = nullptr;
  store->put_asset(meter);
  EXPECT_EQ(*store->asset("A-0002"), meter);
  const std::vector<Asset> all = store->assets();
  ASSERT_EQ(all.size(), 2u);
  EXPECT_EQ(all[0], stage);
  EXPECT_EQ(all[1], meter);
  EXPECT_FALSE(store->asset("A-9999").has_value());
  Asset bad = meter;
  bad.kind = "oven";
  std::string message;
  EXPECT_EQ(kind_of_failure([&] { store->put_asset(bad); }, &message), StoreError::Kind::invalid);
  EXPECT_NE(message.find("oven"), std::string::npos) << message;
  bad = meter;
  bad.due_date = "2028-13-01";
  EXPECT_EQ(kind_of_failure([&] { store->put_asset(bad); }), StoreError::Kind::invalid);
  EXPECT_EQ(*store->asset("A-0002"), meter);
}

TYPED_TEST(RecordStoreTest, runs_of_a_dut_are_oldest_first_across_benches) {
  const auto store = this->open();
  store->add_dut(sample_dut("SN-1"));
  store->add_dut(sample_dut("SN-2"));
  const StoredRun late = sample_run("bench-a", "run-9", "SN-1", "2026-12-24T15:00:00Z");
  const StoredRun early = sample_run("bench-b", "run-1", "SN-1", "2025-03-01T09:00:00Z");
  const StoredRun middle = sample_run("bench-a", "run-2", "SN-1", "2026-01-01T00:00:00Z");
  const StoredRun other = sample_run("bench-a", "run-3", "SN-2", "2026-02-01T00:00:00Z");
  for (const StoredRun& run : {late, early, middle, other}) store->record_run(run);
  EXPECT_EQ(store->runs_of("SN-1"), (std::vector<StoredRun>{early, middle, late}));
  EXPECT_EQ(store->runs_of("SN-2"), std::vector<StoredRun>{other});
  EXPECT_TRUE(store->runs_of("SN-3").empty());
}

TYPED_TEST(RecordStoreTest, headlines_of_a_dut_hold_only_the_wanted_values_in_runs_of_order) {
  const auto store = this->open();
  store->add_dut(sample_dut("SN-1"));
  store->add_dut(sample_dut("SN-2"));
  StoredRun late = sample_run("bench-a", "run-9", "SN-1", "2026-12-24T15:00:00Z");
  late.state = "failed";
  late.equipment_override = true;
  StoredRun early = sample_run("bench-b", "run-1", "SN-1", "2025-03-01T09:00:00Z");
  early.values.push_back({"tumble", "Y", "bias_v", -3.25, 1e-5, std::nullopt, std::nullopt});
  const StoredRun middle = sample_run("bench-a", "run-2", "SN-1", "2026-01-01T00:00:00Z");
  const StoredRun other = sample_run("bench-a", "run-3", "SN-2", "2026-02-01T00:00:00Z");
  for (const StoredRun& run : {late, early, middle, other}) store->record_run(run);
  const std::vector<ValueName> wanted = {{"tumble", "bias_v"}, {"paper", "norm_rms_g"}};
  std::vector<RunHeadlines> expected;
  for (const StoredRun& run : store->runs_of("SN-1"))
    expected.push_back(headlines_of_run(run, wanted));
  const std::vector<RunHeadlines> found = store->headlines_of("SN-1", wanted);
  EXPECT_EQ(found, expected);
  ASSERT_EQ(found.size(), 3u);
  EXPECT_EQ(found[0].run_id, "run-1");
  EXPECT_EQ(found[0].values,
            (std::vector<CalibratedValue>{early.values[0], early.values[2], early.values[3]}));
  EXPECT_EQ(found[2].state, "failed");
  EXPECT_TRUE(found[2].equipment_override);
  EXPECT_EQ(found[2].started_utc, late.started_utc);
  EXPECT_EQ(found[2].sequence_name, "quick-check");
  // A quantity of another model is not the one asked for.
  EXPECT_TRUE(store->headlines_of("SN-1", {{"paper", "bias_v"}}).at(1).values.empty());
  // A name asked for twice: its values once.
  const std::vector<ValueName> twice = {
      {"tumble", "bias_v"}, {"paper", "norm_rms_g"}, {"tumble", "bias_v"}};
  EXPECT_EQ(store->headlines_of("SN-1", twice), expected);
  // No name wanted: the runs alone.
  const std::vector<RunHeadlines> keys = store->headlines_of("SN-1", {});
  ASSERT_EQ(keys.size(), 3u);
  EXPECT_TRUE(keys[1].values.empty());
  EXPECT_EQ(keys[1].run_id, "run-2");
  EXPECT_TRUE(store->headlines_of("SN-3", wanted).empty());
}

TYPED_TEST(RecordStoreTest, forget_runs_touches_one_bench_only) {
  const auto store = this->open();
  store->add_dut(sample_dut("SN-1"));
  store->record_run(sample_run("bench-a", "run-1", "SN-1", "2026-12-24T11:00:00Z"));
  store->record_run(sample_run("bench-a", "run-2", "SN-1", "2026-12-24T12:00:00Z"));
  const StoredRun kept = sample_run("bench-b", "run-1", "SN-1", "2026-12-24T13:00:00Z");
  store->record_run(kept);
  const Certificate issued = store->issue_certificate("bench-a", "run-1", "A. Signer");
  store->forget_runs("bench-a");
  EXPECT_TRUE(store->run_ids("bench-a").empty());
  EXPECT_FALSE(store->run("bench-a", "run-1").has_value());
  EXPECT_EQ(store->run_ids("bench-b"), std::vector<std::string>{"run-1"});
  EXPECT_EQ(store->runs_of("SN-1"), std::vector<StoredRun>{kept});
  EXPECT_EQ(store->certificate(issued.number), std::vector<Certificate>{issued});
  EXPECT_TRUE(store->dut("SN-1").has_value());
  // A rebuild records the runs again: the same content, and the replay afterwards is a no-op.
  const StoredRun again = sample_run("bench-a", "run-1", "SN-1", "2026-12-24T11:00:00Z");
  EXPECT_TRUE(store->record_run(again));
  EXPECT_FALSE(store->record_run(again));
}

TYPED_TEST(RecordStoreTest, certificates_are_numbered_and_reissues_keep_every_revision) {
  const auto store = this->open();
  store->add_dut(sample_dut("SN-1"));
  store->record_run(sample_run("bench-a", "run-1", "SN-1", "2026-12-24T11:00:00Z"));
  store->record_run(sample_run("bench-a", "run-2", "SN-1", "2026-12-24T12:00:00Z"));
  const Certificate first = store->issue_certificate("bench-a", "run-1", "A. Signer");
  EXPECT_TRUE(std::regex_match(first.number, std::regex("CB-[0-9]{4}-[0-9]{6}"))) << first.number;
  EXPECT_EQ(first.number.substr(3, 4), first.issued_utc.substr(0, 4));
  EXPECT_EQ(first.revision, 1);
  EXPECT_EQ(first.dut_serial, "SN-1");
  EXPECT_EQ(first.reason, "");
  const Certificate second = store->issue_certificate("bench-a", "run-2", "A. Signer");
  EXPECT_NE(second.number, first.number);

  std::string message;
  EXPECT_EQ(kind_of_failure([&] { store->issue_certificate("bench-a", "run-1", "B"); }, &message),
            StoreError::Kind::duplicate);
  EXPECT_NE(message.find(first.number), std::string::npos) << message;

  const Certificate revised = store->reissue_certificate(first.number, "B. Signer", "typo");
  EXPECT_EQ(revised.number, first.number);
  EXPECT_EQ(revised.revision, 2);
  EXPECT_EQ(revised.signatory, "B. Signer");
  EXPECT_EQ(revised.reason, "typo");
  EXPECT_EQ(revised.run_id, "run-1");
  const Certificate third = store->reissue_certificate(first.number, "C. Signer", "address");
  EXPECT_EQ(third.revision, 3);
  EXPECT_EQ(store->certificate(first.number), (std::vector<Certificate>{first, revised, third}));
  EXPECT_EQ(store->certificates_of("bench-a", "run-1"),
            (std::vector<Certificate>{first, revised, third}));
  EXPECT_EQ(store->certificates_of("bench-a", "run-2"), std::vector<Certificate>{second});
  EXPECT_TRUE(store->certificate("CB-1999-000001").empty());
}

TYPED_TEST(RecordStoreTest, certificates_are_refused_with_what_is_wrong) {
  const auto store = this->open();
  StoredRun failed = sample_run("bench-a", "run-f", "", "2026-12-24T11:00:00Z");
  failed.state = "failed";
  store->record_run(failed);
  std::string message;
  EXPECT_EQ(kind_of_failure([&] { store->issue_certificate("bench-a", "run-x", "A"); }, &message),
            StoreError::Kind::not_found);
  EXPECT_NE(message.find("run-x"), std::string::npos) << message;
  EXPECT_EQ(kind_of_failure([&] { store->issue_certificate("bench-a", "run-f", "A"); }, &message),
            StoreError::Kind::invalid);
  EXPECT_NE(message.find("failed"), std::string::npos) << message;
  EXPECT_EQ(kind_of_failure([&] { store->reissue_certificate("CB-2026-999999", "A", "why"); }),
            StoreError::Kind::not_found);
  store->record_run(sample_run("bench-a", "run-1", "", "2026-12-24T11:00:00Z"));
  EXPECT_EQ(kind_of_failure([&] { store->issue_certificate("bench-a", "run-1", " "); }),
            StoreError::Kind::invalid);
  const Certificate issued = store->issue_certificate("bench-a", "run-1", "A");
  EXPECT_EQ(kind_of_failure([&] { store->reissue_certificate(issued.number, "A", ""); }),
            StoreError::Kind::invalid);
  EXPECT_EQ(store->certificate(issued.number), std::vector<Certificate>{issued});
}

// Two other processes and a second connection of this one issue certificates at once: every
// number once.
TYPED_TEST(RecordStoreTest, certificate_numbers_are_unique_under_concurrent_processes) {
  constexpr int kPerWriter = 15;
  {
    const auto setup = this->open();
    std::vector<StoredRun> runs;
    for (const std::string prefix : {"p1", "p2", "t1", "t2"}) {
      for (int i = 0; i < kPerWriter; ++i) {
        setup->record_run(
            sample_run("bench-a", prefix + "-" + std::to_string(i), "", "2026-12-24T11:00:00Z"));
      }
    }
  }
  std::vector<std::unique_ptr<base::ChildProcess>> workers;
  for (const std::string prefix : {"p1", "p2"}) {
    workers.push_back(std::make_unique<base::ChildProcess>(std::vector<std::string>{
        CALBENCH_STORE_WORKER, this->location_, "bench-a", prefix, std::to_string(kPerWriter)}));
  }
  std::vector<std::string> numbers[2];
  std::vector<std::thread> threads;
  for (int t = 0; t < 2; ++t) {
    threads.emplace_back([&, t] {
      try {
        const auto store = open_record_store(this->location_);
        for (int i = 0; i < kPerWriter; ++i) {
          const std::string run_id = "t" + std::to_string(t + 1) + "-" + std::to_string(i);
          numbers[t].push_back(store->issue_certificate("bench-a", run_id, "thread").number);
        }
      } catch (const std::exception& error) {
        ADD_FAILURE() << "thread " << t << ": " << error.what();
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  std::vector<std::string> all = numbers[0];
  all.insert(all.end(), numbers[1].begin(), numbers[1].end());
  for (const auto& worker : workers) {
    while (const auto line = worker->read_line(std::chrono::seconds(30))) all.push_back(*line);
    EXPECT_EQ(worker->stop(), 0);
  }
  ASSERT_EQ(all.size(), 4u * kPerWriter);
  EXPECT_EQ(std::set<std::string>(all.begin(), all.end()).size(), all.size());
  const auto store = this->open();
  for (const std::string& number : all) EXPECT_EQ(store->certificate(number).size(), 1u);
}

TYPED_TEST(RecordStoreTest, the_same_run_recorded_by_two_connections_at_once_is_new_once) {
  const auto first = this->open();
  const auto second = this->open();
  int new_count = 0;
  std::mutex count_mutex;
  std::vector<std::thread> threads;
  for (RecordStore* store : {first.get(), second.get()}) {
    threads.emplace_back([&, store] {
      try {
        for (int i = 0; i < 20; ++i) {
          const bool is_new = store->record_run(
              sample_run("bench-a", "run-" + std::to_string(i), "", "2026-12-24T11:00:00Z"));
          const std::scoped_lock lock(count_mutex);
          new_count += is_new ? 1 : 0;
        }
      } catch (const std::exception& error) {
        ADD_FAILURE() << error.what();
      }
    });
  }
  for (std::thread& thread : threads) thread.join();
  EXPECT_EQ(new_count, 20);
  EXPECT_EQ(first->run_ids("bench-a").size(), 20u);
}

TYPED_TEST(RecordStoreTest, an_empty_database_is_migrated_and_a_newer_schema_refused) {
  open_record_store(this->location_)->add_dut(sample_dut("SN-1"));
  EXPECT_EQ(testing::query_text(this->location_, "SELECT version FROM schema_version"), "2");
  EXPECT_EQ(testing::query_text(this->location_, "SELECT COUNT(*) FROM schema_version"), "1");
  for (const char* table :
       {"runs", "run_equipment", "run_values", "assets", "certificates", "counters"}) {
    EXPECT_EQ(testing::query_text(this->location_, std::string("SELECT COUNT(*) FROM ") + table),
              "0")
        << table;
  }
  // Opening again migrates nothing and keeps the data.
  EXPECT_TRUE(open_record_store(this->location_)->dut("SN-1").has_value());
  EXPECT_EQ(testing::query_text(this->location_, "SELECT COUNT(*) FROM schema_version"), "1");

  testing::execute(this->location_, "UPDATE schema_version SET version = 3");
  std::string message;
  EXPECT_EQ(kind_of_failure([&] { open_record_store(this->location_); }, &message),
            StoreError::Kind::schema);
  EXPECT_NE(message.find("schema version 3"), std::string::npos) << message;
  EXPECT_NE(message.find("newer"), std::string::npos) << message;
  EXPECT_EQ(testing::query_text(this->location_, "SELECT version FROM schema_version"), "3");
}

TYPED_TEST(RecordStoreTest, a_version_1_store_is_migrated_to_2_keeping_its_runs) {
  {
    const auto store = this->open();
    store->add_dut(sample_dut("SN-1"));
    store->record_run(sample_run("bench-a", "run-1", "SN-1", "2026-12-24T11:00:00Z"));
  }
  // What a calbench of schema 1 left: run_values without their DUT and its index, version 1.
  testing::execute(this->location_, "DROP INDEX run_values_by_dut");
  testing::execute(this->location_, "ALTER TABLE run_values DROP COLUMN dut_serial");
  testing::execute(this->location_, "UPDATE schema_version SET version = 1");
  const auto store = this->open();
  EXPECT_EQ(testing::query_text(this->location_, "SELECT version FROM schema_version"), "2");
  EXPECT_EQ(store->run("bench-a", "run-1"),
            sample_run("bench-a", "run-1", "SN-1", "2026-12-24T11:00:00Z"));
  // The values of the run recorded by schema 1 have their DUT now.
  EXPECT_EQ(store->headlines_of("SN-1", {{"tumble", "bias_v"}}).at(0).values,
            (std::vector<CalibratedValue>{
                sample_run("bench-a", "run-1", "SN-1", "2026-12-24T11:00:00Z").values[0]}));
  EXPECT_EQ(testing::query_text(this->location_,
                                "SELECT COUNT(*) FROM run_values WHERE dut_serial = 'SN-1'"),
            "3");
  // The index is there: creating it a second time fails.
  EXPECT_ANY_THROW(testing::execute(this->location_,
                                    "CREATE INDEX run_values_by_dut ON run_values (dut_serial)"));
}

TYPED_TEST(RecordStoreTest, the_location_is_named_without_secrets) {
  const auto store = this->open();
  const std::string location = store->location();
  EXPECT_FALSE(location.empty());
  EXPECT_EQ(location.find("password"), std::string::npos) << location;
}

}  // namespace
}  // namespace calbench::store
