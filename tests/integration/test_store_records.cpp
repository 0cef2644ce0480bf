// The record store end to end: the real calbench-sim, calbenchd and calbench on loopback, with
// SQLite (the default DATA/records.sqlite) and a private PostgreSQL 15 (one cluster for the
// whole test program, tests/support/postgres_cluster.hpp). kill -9 of calbenchd at random
// moments of a campaign, then the store equals a rebuild from the run directories; kill -9 while
// certificates are issued, then each is whole or absent, its number used once; two daemons
// of two benches on one database; the database stopped mid-run and started again; the unknown
// DUT, the expired equipment and the malformed store location, each a clear error.
#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>

#include <future>
#include <map>
#include <mutex>
#include <random>
#include <set>
#include <thread>

#include "bench_processes.hpp"
#include "calbench/store/record_store.hpp"
#include "daemon_under_test.hpp"
#include "postgres_cluster.hpp"
#include "test_time.hpp"

namespace calbench::testing {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;

json bench_named(const std::string& name) {
  json bench = read_json(source_dir / "config" / "sim-bench.json");
  bench["name"] = name;
  return bench;
}

json quick_check() { return read_json(source_dir / "sequences" / "quick-check.json"); }

// One private PostgreSQL for the program; each test takes a database of its own.
test_support::PostgresCluster& cluster() {
  static test_support::PostgresCluster c;
  if (!c.running()) c.start();
  return c;
}
std::string fresh_database(const std::string& name) {
  return "postgresql:" + cluster().create_database(name);
}

// Every run of one bench in the store, by id.
std::map<std::string, store::StoredRun> runs_of_bench(const std::string& location,
                                                      const std::string& bench) {
  const auto s = store::open_record_store(location);
  std::map<std::string, store::StoredRun> out;
  for (const std::string& id : s->run_ids(bench)) out[id] = *s->run(bench, id);
  return out;
}

// Until no run of the daemon is running, queued or waiting; false after `timeout`.
bool wait_until_settled(const cli::ApiClient& api, std::size_t runs, std::chrono::seconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + test_support::within(timeout);
  while (std::chrono::steady_clock::now() < deadline) {
    const auto r = api.get("/api/v1/runs");
    if (r.status == 200) {
      const json list = json::parse(r.body)["runs"];
      std::size_t ended = 0;
      for (const json& run : list) {
        const std::string s = run.value("state", "");
        if (s == "completed" || s == "aborted" || s == "failed" || s == "interrupted") ++ended;
      }
      if (list.size() == runs && ended == runs) return true;
    }
    std::this_thread::sleep_for(50ms);
  }
  return false;
}

// Until the child exits (at most `timeout`, then it is stopped): its wait status.
int wait_exit(cli::ChildProcess& p, std::chrono::seconds timeout = 60s) {
  const auto deadline = std::chrono::steady_clock::now() + test_support::within(timeout);
  while (p.running() && std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(20ms);
  return p.stop();
}

// calbench with `args`: its exit code (-1 when it did not exit by itself).
int run_calbench(const std::vector<std::string>& args, const fs::path& output) {
  cli::ChildProcess p(bin_dir / "calbench", args, output);
  const int status = wait_exit(p);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// kill -9 of calbenchd at random moments of a campaign of queued quick-checks; after the last
// start the store holds every run directory, and a rebuild from them changes nothing.
// `database`: a PostgreSQL location, or empty for the default SQLite file.
void kill_nine_then_rebuild(const std::string& name, const std::string& database) {
  BenchProcesses bench(name, 0, bench_named(name));
  const std::vector<std::string> store_flag =
      database.empty() ? std::vector<std::string>{} : std::vector<std::string>{"--store", database};
  const std::string location =
      database.empty() ? (bench.data_dir() / "records.sqlite").string() : database;
  const unsigned seed = std::random_device{}();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937 random(seed);
  json body = quick_check();
  body["queue"] = true;
  std::size_t submitted = 0;
  for (int round = 0; round < 4; ++round) {
    bench.start_daemon(store_flag);
    for (int i = 0; i < 2; ++i) {
      const auto r = bench.api().post("/api/v1/runs", body.dump());
      ASSERT_TRUE(r.status == 201 || r.status == 202) << r.body;
      ++submitted;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(random() % 400));
    bench.kill_daemon();
  }
  bench.start_daemon(store_flag);
  ASSERT_TRUE(wait_until_settled(bench.api(), submitted, 60s)) << slurp(bench.dir() / "daemon.log");
  ASSERT_EQ(bench.stop_daemon(), 0);  // SIGTERM: the store writer records what waits first

  const auto recorded = runs_of_bench(location, name);
  std::set<std::string> dirs;
  // The store holds the runs whose campaign started; a queued run that the kill ended before it
  // started has nothing to record.
  for (const auto& entry : fs::directory_iterator(bench.data_dir() / "runs")) {
    const json info = json::parse(slurp(entry.path() / "run.json"));
    const std::string state = info.value("state", "");
    if (!info.value("started", "").empty() && state != "queued" && state != "created")
      dirs.insert(entry.path().filename().string());
  }
  std::set<std::string> ids;
  for (const auto& [id, run] : recorded) ids.insert(id);
  EXPECT_EQ(ids, dirs);

  std::vector<std::string> args{"records", "rebuild", bench.data_dir().string(), "--config",
                                (bench.dir() / "sim-ready.json").string()};
  args.insert(args.end(), store_flag.begin(), store_flag.end());
  ASSERT_EQ(run_calbench(args, bench.dir() / "rebuild.log"), 0)
      << slurp(bench.dir() / "rebuild.log");
  EXPECT_NE(slurp(bench.dir() / "rebuild.log")
                .find(std::to_string(dirs.size()) + " of " + std::to_string(dirs.size()) +
                      " run directories recorded"),
            std::string::npos)
      << slurp(bench.dir() / "rebuild.log");
  const auto rebuilt = runs_of_bench(location, name);
  EXPECT_EQ(rebuilt.size(), recorded.size());
  for (const auto& [id, run] : recorded) {
    ASSERT_TRUE(rebuilt.count(id)) << id;
    EXPECT_EQ(rebuilt.at(id), run) << id;
  }
}

TEST(StoreRecords, KillNineAtRandomMomentsThenTheSqliteStoreEqualsARebuild) {
  kill_nine_then_rebuild("bench-kill-sqlite", "");
}

TEST(StoreRecords, KillNineAtRandomMomentsThenThePostgresStoreEqualsARebuild) {
  kill_nine_then_rebuild("bench-kill-pg", fresh_database("kill_nine"));
}

// Every certificate of the bench's runs, by run (every revision, oldest first).
std::map<std::string, std::vector<store::Certificate>> certificates_of_bench(
    const std::string& location, const std::string& bench) {
  const auto s = store::open_record_store(location);
  std::map<std::string, std::vector<store::Certificate>> out;
  for (const std::string& id : s->run_ids(bench))
    if (auto c = s->certificates_of(bench, id); !c.empty()) out[id] = std::move(c);
  return out;
}

// The counter of a certificate number "CB-YYYY-NNNNNN".
long counter_of(const std::string& number) {
  return std::stol(number.substr(number.rfind('-') + 1));
}

// kill -9 of calbenchd at random moments while clients issue and re-issue certificates of its
// completed runs. Afterwards every certificate is in the store whole (its number, every
// revision from 1 with its signatory and date) or not at all; every one a client was answered
// with is there; the numbers are one per run and, the counter being part of each issuing
// transaction, exactly 1..N (none lost to a kill, none reused by the next issue); and a rebuild
// from the run directories gives the same runs and keeps the certificates as they are.
void kill_nine_while_issuing_then_rebuild(const std::string& name, const std::string& database) {
  BenchProcesses bench(name, 0, bench_named(name));
  const std::vector<std::string> store_flag =
      database.empty() ? std::vector<std::string>{} : std::vector<std::string>{"--store", database};
  const std::string location =
      database.empty() ? (bench.data_dir() / "records.sqlite").string() : database;
  const unsigned seed = std::random_device{}();
  SCOPED_TRACE("seed " + std::to_string(seed));
  std::mt19937 random(seed);
  bench.start_daemon(store_flag);
  json body = quick_check();
  body["queue"] = true;
  body["metadata"]["dut"] = {{"serial", "SN-CERT-1"}, {"register", json::object()}};
  constexpr std::size_t run_count = 4;  // the last one is issued only after the kills
  std::vector<std::string> ids;
  for (std::size_t i = 0; i < run_count; ++i) {
    const auto r = bench.api().post("/api/v1/runs", body.dump());
    ASSERT_TRUE(r.status == 201 || r.status == 202) << r.body;
    ids.push_back(json::parse(r.body).at("id"));
  }
  ASSERT_TRUE(wait_until_settled(bench.api(), run_count, 120s))
      << slurp(bench.dir() / "daemon.log");
  // The store writer records a run when it starts and again after its end: wait (bounded) for
  // every run's record at its end, since only a completed run can be issued a certificate.
  const auto ended_records = [&] {
    std::size_t ended = 0;
    for (const auto& [id, run] : runs_of_bench(location, name)) ended += run.state != "running";
    return ended;
  };
  const auto recorded_deadline = std::chrono::steady_clock::now() + test_support::within(30s);
  while (ended_records() < run_count && std::chrono::steady_clock::now() < recorded_deadline)
    std::this_thread::sleep_for(50ms);
  ASSERT_EQ(ended_records(), run_count);

  std::mutex answered_mutex;
  std::set<std::pair<std::string, int>> answered;  // (number, revision) answered with 201
  const auto client = [&](const std::string& id, int requests) {
    const auto s = store::open_record_store(location);
    try {
      for (int i = 0; i < requests; ++i) {
        const auto held = s->certificates_of(name, id);
        const auto r =
            held.empty()
                ? bench.api().post("/api/v1/certificates",
                                   json{{"run", id}, {"signatory", "A. Signer"}}.dump())
                : bench.api().post(
                      "/api/v1/certificates/" + held.back().number + "/revisions",
                      json{{"signatory", "B. Signer"}, {"reason", "round " + std::to_string(i)}}
                          .dump());
        if (r.status == 201) {
          const json c = json::parse(r.body);
          const std::scoped_lock lock(answered_mutex);
          answered.insert({c.at("number"), c.at("revision")});
        }
      }
    } catch (const std::exception&) {
      // The daemon was killed under the request: what the store holds is checked below.
    }
  };
  for (int round = 0; round < 5; ++round) {
    if (round > 0) bench.start_daemon(store_flag);
    std::vector<std::thread> clients;
    for (std::size_t i = 0; i + 1 < run_count; ++i) clients.emplace_back(client, ids[i], 6);
    std::this_thread::sleep_for(std::chrono::milliseconds(random() % 60));
    bench.kill_daemon();
    for (std::thread& t : clients) t.join();
  }
  bench.start_daemon(store_flag);
  const auto spare = bench.api().post("/api/v1/certificates",
                                      json{{"run", ids.back()}, {"signatory", "A. Signer"}}.dump());
  ASSERT_EQ(spare.status, 201) << spare.body;
  const std::string spare_number = json::parse(spare.body).at("number");
  ASSERT_EQ(bench.stop_daemon(), 0);

  const auto certificates = certificates_of_bench(location, name);
  std::set<long> counters;
  std::set<std::pair<std::string, int>> held;
  for (const auto& [id, revisions] : certificates) {
    ASSERT_FALSE(revisions.empty()) << id;
    const std::string& number = revisions.front().number;
    EXPECT_TRUE(counters.insert(counter_of(number)).second) << number << " of two runs";
    std::set<int> numbers_of_revisions;
    for (const store::Certificate& c : revisions) {
      EXPECT_EQ(c.number, number) << id;
      EXPECT_EQ(c.bench_id, name);
      EXPECT_EQ(c.run_id, id);
      EXPECT_EQ(c.dut_serial, "SN-CERT-1");
      EXPECT_FALSE(c.issued_utc.empty()) << number;
      EXPECT_EQ(c.signatory, c.revision == 1 ? "A. Signer" : "B. Signer") << number;
      EXPECT_EQ(c.reason.empty(), c.revision == 1) << number;
      numbers_of_revisions.insert(c.revision);
      held.insert({c.number, c.revision});
    }
    EXPECT_EQ(numbers_of_revisions.size(), revisions.size()) << number;
    EXPECT_EQ(*numbers_of_revisions.begin(), 1) << number;
    EXPECT_EQ(*numbers_of_revisions.rbegin(), int(revisions.size())) << number;
  }
  for (const auto& a : answered)
    EXPECT_TRUE(held.count(a)) << a.first << " revision " << a.second << " was answered, not kept";
  ASSERT_TRUE(certificates.count(ids.back()));
  EXPECT_EQ(certificates.at(ids.back()).front().number, spare_number);
  // Every number from 1 to the last one issued, each once: no number was used by a killed issue,
  // and the one issued after the kills is the next.
  ASSERT_FALSE(counters.empty());
  EXPECT_EQ(*counters.begin(), 1);
  EXPECT_EQ(*counters.rbegin(), long(counters.size()));
  EXPECT_EQ(counter_of(spare_number), long(counters.size()));

  const auto recorded = runs_of_bench(location, name);
  std::vector<std::string> args{"records", "rebuild", bench.data_dir().string(), "--config",
                                (bench.dir() / "sim-ready.json").string()};
  args.insert(args.end(), store_flag.begin(), store_flag.end());
  ASSERT_EQ(run_calbench(args, bench.dir() / "rebuild.log"), 0)
      << slurp(bench.dir() / "rebuild.log");
  EXPECT_EQ(runs_of_bench(location, name), recorded);
  EXPECT_EQ(certificates_of_bench(location, name), certificates);
}

TEST(StoreRecords, KillNineWhileIssuingCertificatesThenTheSqliteStoreIsWholeAndEqualsARebuild) {
  kill_nine_while_issuing_then_rebuild("bench-cert-sqlite", "");
}

TEST(StoreRecords, KillNineWhileIssuingCertificatesThenThePostgresStoreIsWholeAndEqualsARebuild) {
  kill_nine_while_issuing_then_rebuild("bench-cert-pg", fresh_database("kill_nine_certificates"));
}

// Two benches, two daemons, one PostgreSQL: 20 quick-checks queued on each at once, all naming
// one DUT that both register. Every run is recorded once, to its own bench; the DUT once.
TEST(StoreRecords, TwoDaemonsOnOneDatabaseRecordEveryRunOnceEachToItsBench) {
  const std::string database = fresh_database("two_benches");
  BenchProcesses a("store-lab-a", 0, bench_named("bench-a"));
  BenchProcesses b("store-lab-b", 0, bench_named("bench-b"));
  a.start_daemon({"--store", database});
  b.start_daemon({"--store", database});
  json body = quick_check();
  body["queue"] = true;
  body["metadata"]["dut"] = {{"serial", "SN-LAB-1"},
                             {"register", {{"manufacturer", "ACME"}, {"model", "A3"}}}};
  constexpr std::size_t runs_per_bench = 20;
  const auto submit_all = [&](const BenchProcesses& bench) {
    std::vector<std::string> ids;
    for (std::size_t i = 0; i < runs_per_bench; ++i) {
      const auto r = bench.api().post("/api/v1/runs", body.dump());
      if (r.status != 201 && r.status != 202)
        ADD_FAILURE() << r.status << " " << r.body;
      else
        ids.push_back(json::parse(r.body).at("id"));
    }
    return ids;
  };
  auto ids_a = std::async(std::launch::async, submit_all, std::cref(a));
  auto ids_b = std::async(std::launch::async, submit_all, std::cref(b));
  const std::vector<std::string> submitted_a = ids_a.get(), submitted_b = ids_b.get();
  ASSERT_TRUE(wait_until_settled(a.api(), runs_per_bench, 240s)) << slurp(a.dir() / "daemon.log");
  ASSERT_TRUE(wait_until_settled(b.api(), runs_per_bench, 240s)) << slurp(b.dir() / "daemon.log");
  ASSERT_EQ(a.stop_daemon(), 0);
  ASSERT_EQ(b.stop_daemon(), 0);

  const auto s = store::open_record_store(database);
  for (const auto& [bench, submitted] :
       {std::pair{std::string("bench-a"), submitted_a}, {std::string("bench-b"), submitted_b}}) {
    std::vector<std::string> ids = s->run_ids(bench);
    std::sort(ids.begin(), ids.end());
    std::vector<std::string> expected = submitted;
    std::sort(expected.begin(), expected.end());
    EXPECT_EQ(ids, expected) << bench;
    for (const std::string& id : ids) {
      const auto run = s->run(bench, id);
      EXPECT_EQ(run->bench_id, bench);
      EXPECT_EQ(run->state, "completed") << id;
      EXPECT_EQ(run->dut_serial, "SN-LAB-1");
      EXPECT_FALSE(run->values.empty());
    }
  }
  EXPECT_EQ(s->runs_of("SN-LAB-1").size(), 2 * runs_per_bench);
  std::size_t duts = 0;
  for (const store::Dut& d : s->duts()) duts += d.serial == "SN-LAB-1";
  EXPECT_EQ(duts, 1u);
}

// PostgreSQL stopped while a run is under way and started again: the run completes as if
// nothing happened, and its record catches up.
TEST(StoreRecords, TheDatabaseStoppedMidRunTheRunCompletesAndTheStoreCatchesUp) {
  const std::string database = fresh_database("stopped_mid_run");
  BenchProcesses bench("store-away", 0.02, bench_named("bench-away"));
  bench.start_daemon({"--store", database, "--store-retry-max-s", "0.2"});
  const std::string id = bench.submit(source_dir / "sequences" / "quick-check.json");
  ASSERT_TRUE(wait_for_text(bench.run_dir(id) / "journal.jsonl", "\"type\":\"reading\"", 20s));
  cluster().stop();
  EXPECT_EQ(bench.wait_for_end(id), "completed");
  EXPECT_TRUE(wait_for_text(bench.dir() / "daemon.log", "cannot be used", 10s))
      << slurp(bench.dir() / "daemon.log");
  cluster().start();
  const auto deadline = std::chrono::steady_clock::now() + test_support::within(20s);
  std::optional<store::StoredRun> stored;
  while (std::chrono::steady_clock::now() < deadline) {
    try {
      stored = store::open_record_store(database)->run("bench-away", id);
    } catch (const store::StoreError&) {
      stored.reset();
    }
    if (stored && stored->state == "completed") break;
    std::this_thread::sleep_for(100ms);
  }
  ASSERT_TRUE(stored) << slurp(bench.dir() / "daemon.log");
  EXPECT_EQ(stored->state, "completed");
  EXPECT_FALSE(stored->values.empty());
  EXPECT_TRUE(wait_for_text(bench.dir() / "daemon.log", "answers again", 5s));
  EXPECT_EQ(bench.stop_daemon(), 0);
}

// An unknown DUT and equipment past its due date refused at submission over HTTP, each naming
// its pointer; the override accepted and recorded.
TEST(StoreRecords, AnUnknownDutAndExpiredEquipmentAreRefusedWithTheirPointers) {
  json bench_config = bench_named("bench-checks");
  bench_config["meters"][1]["asset"] = "DMM-Y-1";
  BenchProcesses bench("store-checks", 0, bench_config);
  bench.start_daemon();
  const std::string location = (bench.data_dir() / "records.sqlite").string();
  {
    const auto s = store::open_record_store(location);
    s->put_asset({"DMM-Y-1", "meter", "HP", "34401A", "MY-1", "C-17", "2019-01-01", "2020-01-01",
                  nullptr, ""});
  }
  json body = quick_check();
  body["metadata"]["dut"] = {{"serial", "SN-NOBODY"}};
  auto r = bench.api().post("/api/v1/runs", body.dump());
  EXPECT_EQ(r.status, 400) << r.body;
  json answer = json::parse(r.body);
  // The equipment is checked first: the bench's problem, at its pointer.
  EXPECT_EQ(answer["errors"][0]["pointer"], "/meters/1/asset") << r.body;
  EXPECT_NE(
      answer["errors"][0]["reason"].get<std::string>().find("due for calibration on 2020-01-01"),
      std::string::npos);
  body["equipment_override"] = true;
  r = bench.api().post("/api/v1/runs", body.dump());
  EXPECT_EQ(r.status, 400) << r.body;
  answer = json::parse(r.body);
  EXPECT_EQ(answer["error"], "unknown DUT");
  EXPECT_EQ(answer["errors"][0]["pointer"], "/metadata/dut/serial");
  body["metadata"]["dut"]["register"] = json::object();
  r = bench.api().post("/api/v1/runs", body.dump());
  ASSERT_EQ(r.status, 201) << r.body;
  const std::string id = json::parse(r.body).at("id");
  EXPECT_EQ(bench.wait_for_end(id), "completed");
  ASSERT_EQ(bench.stop_daemon(), 0);
  const auto stored = store::open_record_store(location)->run("bench-checks", id);
  ASSERT_TRUE(stored);
  EXPECT_TRUE(stored->equipment_override);
  EXPECT_EQ(stored->dut_serial, "SN-NOBODY");
  EXPECT_NE(slurp(bench.run_dir(id) / "report.html").find("equipment override"), std::string::npos);
}

// A store location that can never be used: calbenchd does not start (exit 2) and says which
// flag or field and why, without the password; `calbench records rebuild` likewise.
TEST(StoreRecords, AMalformedStoreLocationIsAClearErrorWithoutItsSecret) {
  BenchProcesses bench("store-bad", 0, bench_named("bench-bad"));
  cli::ChildProcess daemon(bin_dir / "calbenchd",
                           {"--config", (bench.dir() / "sim-ready.json").string(), "--data-dir",
                            bench.data_dir().string(), "--listen", "127.0.0.1:0", "--store",
                            "mysql://bench:s3cret@db/records"},
                           bench.dir() / "bad.log");
  const int status = wait_exit(daemon, 20s);
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 2) << status;
  const std::string log = slurp(bench.dir() / "bad.log");
  EXPECT_NE(log.find("--store mysql://bench@db/records"), std::string::npos) << log;
  EXPECT_NE(log.find("'mysql'"), std::string::npos) << log;
  EXPECT_EQ(log.find("s3cret"), std::string::npos) << log;

  EXPECT_EQ(run_calbench({"records", "rebuild", bench.data_dir().string(), "--store",
                          "postgresql://bench:s3cret@[::1/records"},
                         bench.dir() / "rebuild.log"),
            2);
  const std::string rebuild = slurp(bench.dir() / "rebuild.log");
  EXPECT_NE(rebuild.find("the record store"), std::string::npos) << rebuild;
  EXPECT_EQ(rebuild.find("s3cret"), std::string::npos) << rebuild;
}

}  // namespace
}  // namespace calbench::testing
