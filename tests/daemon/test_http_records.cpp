// The lab's records API (daemon/server/http_records.cpp) on a real SQLite record store: DUTs,
// assets, certificates and a DUT's history, their errors, answered as calbenchd answers them.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <cstring>
#include <filesystem>
#include <limits>
#include <nlohmann/json.hpp>
#include <random>
#include <set>

#include "calbench/store/record_store.hpp"
#include "dut_history.hpp"
#include "history_table.hpp"
#include "http_records.hpp"

namespace {

namespace fs = std::filesystem;
namespace http = boost::beast::http;
using calbench::daemon::HttpRequest;
using calbench::daemon::HttpResponse;
using nlohmann::json;
namespace store = calbench::store;

constexpr const char* this_bench = "bench-a";

class RecordsApi : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("calbench-records-api-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
    store_ = std::shared_ptr<store::RecordStore>(
        store::open_record_store((dir_ / "records.sqlite").string()));
  }
  void TearDown() override { fs::remove_all(dir_); }

  HttpResponse send(http::verb verb, const std::string& target, const std::string& body = "") {
    HttpRequest req{verb, target, 11};
    req.body() = body;
    req.prepare_payload();
    const auto segments = calbench::daemon::split_path(calbench::daemon::path_of(target));
    return calbench::daemon::records_request(store_, this_bench, req, *segments);
  }
  static json body_of(const HttpResponse& r) { return json::parse(r.body()); }
  static int status_of(const HttpResponse& r) { return r.result_int(); }

  void add_dut(const std::string& serial) {
    ASSERT_EQ(status_of(send(
                  http::verb::post, "/api/v1/duts",
                  json{{"serial", serial}, {"manufacturer", "Acme"}, {"model", "ACC-3"}}.dump())),
              201);
  }

  // A run of `serial` recorded as the store sink records one: the tumble model's X bias and
  // scale factor with u, U and k.
  void record(const std::string& run_id, const std::string& serial, const std::string& state,
              const std::string& ended, double bias_v, double bias_U, double scale,
              double scale_U) {
    store::StoredRun run;
    run.bench_id = this_bench;
    run.run_id = run_id;
    run.dut_serial = serial;
    run.state = state;
    run.sequence_name = "quick-check";
    run.started_utc = ended;
    run.ended_utc = ended;
    run.values = {{"tumble", "X", "bias_v", bias_v, bias_U / 2, bias_U, 2.0},
                  {"tumble", "X", "scale_factor_v_per_g", scale, scale_U / 2, scale_U, 2.0},
                  {"paper", "X", "additive_v", 1.0, std::nullopt, std::nullopt, std::nullopt}};
    store_->record_run(run);
  }

  fs::path dir_;
  std::shared_ptr<store::RecordStore> store_;
};

TEST_F(RecordsApi, AddsListsAndShowsDuts) {
  const HttpResponse added = send(http::verb::post, "/api/v1/duts",
                                  json{{"serial", "SN 0042/B"},
                                       {"manufacturer", "Acme"},
                                       {"model", "ACC-3"},
                                       {"owner", "Lab A"},
                                       {"customer", "Customer B"},
                                       {"notes", "mounted on plate 2"}}
                                      .dump());
  ASSERT_EQ(status_of(added), 201) << added.body();
  EXPECT_EQ(body_of(added)["serial"], "SN 0042/B");
  EXPECT_FALSE(body_of(added)["registered"].get<std::string>().empty());
  add_dut("SN-0001");
  const json list = body_of(send(http::verb::get, "/api/v1/duts"));
  ASSERT_EQ(list["duts"].size(), 2u);
  EXPECT_EQ(list["duts"][0]["serial"], "SN 0042/B");  // by serial
  EXPECT_EQ(list["duts"][1]["serial"], "SN-0001");
  // A serial with a space and a slash, percent-escaped in the path.
  const HttpResponse one = send(http::verb::get, "/api/v1/duts/SN%200042%2FB");
  ASSERT_EQ(status_of(one), 200) << one.body();
  EXPECT_EQ(body_of(one)["customer"], "Customer B");
  EXPECT_EQ(body_of(one)["runs"], json::array());
}

TEST_F(RecordsApi, RefusesADuplicateSerialNamingIt) {
  add_dut("SN-0001");
  const HttpResponse again =
      send(http::verb::post, "/api/v1/duts", json{{"serial", "SN-0001"}}.dump());
  EXPECT_EQ(status_of(again), 409);
  const std::string error = body_of(again)["error"];
  EXPECT_NE(error.find("SN-0001"), std::string::npos) << error;
  EXPECT_NE(error.find("registered already"), std::string::npos) << error;
  EXPECT_EQ(body_of(send(http::verb::get, "/api/v1/duts"))["duts"].size(), 1u);
}

TEST_F(RecordsApi, NamesEveryBadFieldOfADut) {
  const HttpResponse r =
      send(http::verb::post, "/api/v1/duts", json{{"manufacturer", 3}, {"colour", "red"}}.dump());
  ASSERT_EQ(status_of(r), 400);
  const json errors = body_of(r)["errors"];
  std::set<std::string> pointers;
  for (const json& e : errors) pointers.insert(e["pointer"].get<std::string>());
  EXPECT_EQ(pointers, (std::set<std::string>{"/serial", "/manufacturer", "/colour"})) << r.body();
  EXPECT_EQ(status_of(send(http::verb::post, "/api/v1/duts", "{not json")), 400);
  EXPECT_EQ(status_of(send(http::verb::post, "/api/v1/duts", "[]")), 400);
  EXPECT_EQ(status_of(send(http::verb::post, "/api/v1/duts", json{{"serial", ""}}.dump())), 400);
  EXPECT_EQ(status_of(send(http::verb::post, "/api/v1/duts", json{{"serial", " x"}}.dump())), 400);
  EXPECT_TRUE(body_of(send(http::verb::get, "/api/v1/duts"))["duts"].empty());
}

TEST_F(RecordsApi, AnUnknownDutIsA404SayingHowToRegisterOne) {
  const HttpResponse r = send(http::verb::get, "/api/v1/duts/SN-9999/history");
  EXPECT_EQ(status_of(r), 404);
  EXPECT_NE(body_of(r)["error"].get<std::string>().find("SN-9999"), std::string::npos);
  EXPECT_EQ(status_of(send(http::verb::get, "/api/v1/duts/SN-9999")), 404);
  EXPECT_EQ(status_of(send(http::verb::get, "/api/v1/duts/bad%zz")), 404);
  EXPECT_EQ(status_of(send(http::verb::get, "/api/v1/duts/x/nothing")), 404);
  EXPECT_EQ(status_of(send(http::verb::delete_, "/api/v1/duts")), 405);
  EXPECT_EQ(status_of(send(http::verb::post, "/api/v1/duts/SN-9999")), 405);
}

TEST_F(RecordsApi, AddsReplacesAndListsAssetsWithTheirDueDates) {
  const json meter = {
      {"asset_number", "LAB-DMM-07"},
      {"kind", "meter"},
      {"manufacturer", "Agilent"},
      {"model", "34401A"},
      {"serial", "MY1234"},
      {"certificate_number", "C-2025-311"},
      {"issued_date", "2025-03-01"},
      {"due_date", "2026-03-01"},
      {"stated_uncertainty", {{"source", "C-2025-311"}, {"terms", json::object()}}}};
  ASSERT_EQ(status_of(send(http::verb::post, "/api/v1/assets", meter.dump())), 201);
  EXPECT_EQ(status_of(send(http::verb::post, "/api/v1/assets", meter.dump())), 409);
  json renewed = meter;
  renewed.erase("asset_number");
  renewed["certificate_number"] = "C-2026-120";
  renewed["issued_date"] = "2026-02-20";
  renewed["due_date"] = "2999-02-20";
  const HttpResponse replaced = send(http::verb::put, "/api/v1/assets/LAB-DMM-07", renewed.dump());
  ASSERT_EQ(status_of(replaced), 200) << replaced.body();
  EXPECT_EQ(body_of(replaced)["past_due"], false);
  const json stage = {{"kind", "stage"}, {"due_date", "2001-01-01"}};
  ASSERT_EQ(status_of(send(http::verb::put, "/api/v1/assets/LAB-STAGE-1", stage.dump())), 201);
  const json list = body_of(send(http::verb::get, "/api/v1/assets"));
  ASSERT_EQ(list["assets"].size(), 2u);
  EXPECT_EQ(list["assets"][0]["certificate_number"], "C-2026-120");
  EXPECT_EQ(list["assets"][0]["stated_uncertainty"]["source"], "C-2025-311");
  EXPECT_EQ(list["assets"][1]["past_due"], true);
  EXPECT_LT(list["assets"][1]["days_to_due"].get<long>(), -9000);
  EXPECT_EQ(body_of(send(http::verb::get, "/api/v1/assets/LAB-STAGE-1"))["kind"], "stage");
  EXPECT_EQ(status_of(send(http::verb::get, "/api/v1/assets/LAB-NONE")), 404);
}

TEST_F(RecordsApi, NamesEveryBadFieldOfAnAsset) {
  const json bad = {{"kind", "oven"},
                    {"issued_date", "2026-02-30"},
                    {"due_date", "2026-01-01"},
                    {"stated_uncertainty", 5},
                    {"asset_number", "OTHER"}};
  const HttpResponse r = send(http::verb::put, "/api/v1/assets/LAB-1", bad.dump());
  ASSERT_EQ(status_of(r), 400);
  const json errors = body_of(r)["errors"];
  std::set<std::string> pointers;
  for (const json& e : errors) pointers.insert(e["pointer"].get<std::string>());
  EXPECT_EQ(pointers, (std::set<std::string>{"/kind", "/issued_date", "/stated_uncertainty",
                                             "/asset_number"}))
      << r.body();
  const HttpResponse backwards = send(
      http::verb::put, "/api/v1/assets/LAB-1",
      json{{"kind", "meter"}, {"issued_date", "2026-05-01"}, {"due_date", "2026-01-01"}}.dump());
  ASSERT_EQ(status_of(backwards), 400);
  EXPECT_EQ(body_of(backwards)["errors"][0]["pointer"], "/due_date");
  EXPECT_EQ(
      status_of(send(http::verb::put, "/api/v1/assets/LAB-1", json{{"kind", "meter"}}.dump())),
      400);  // no due date
  EXPECT_TRUE(body_of(send(http::verb::get, "/api/v1/assets"))["assets"].empty());
}

TEST_F(RecordsApi, IssuesAndReissuesACertificateKeepingEveryRevision) {
  add_dut("SN-0001");
  record("run-1", "SN-0001", "completed", "2026-01-10T10:00:00.000000Z", 2.5, 0.001, 1.0, 0.0004);
  const HttpResponse issued = send(http::verb::post, "/api/v1/certificates",
                                   json{{"run", "run-1"}, {"signatory", "A. Metrologist"}}.dump());
  ASSERT_EQ(status_of(issued), 201) << issued.body();
  const json c = body_of(issued);
  const std::string number = c["number"];
  EXPECT_FALSE(number.empty());
  EXPECT_EQ(c["revision"], 1);
  EXPECT_EQ(c["bench"], this_bench);
  EXPECT_EQ(c["dut"], "SN-0001");
  EXPECT_EQ(c["revisions"].size(), 1u);

  const HttpResponse twice = send(http::verb::post, "/api/v1/certificates",
                                  json{{"run", "run-1"}, {"signatory", "B"}}.dump());
  EXPECT_EQ(status_of(twice), 409);
  EXPECT_NE(body_of(twice)["error"].get<std::string>().find(number), std::string::npos);

  const HttpResponse no_reason =
      send(http::verb::post, "/api/v1/certificates/" + number + "/revisions",
           json{{"signatory", "A. Metrologist"}}.dump());
  EXPECT_EQ(status_of(no_reason), 400);
  const HttpResponse reissued =
      send(http::verb::post, "/api/v1/certificates/" + number + "/revisions",
           json{{"signatory", "B. Head"}, {"reason", "customer's address corrected"}}.dump());
  ASSERT_EQ(status_of(reissued), 201) << reissued.body();
  EXPECT_EQ(body_of(reissued)["revision"], 2);

  const json shown = body_of(send(http::verb::get, "/api/v1/certificates/" + number));
  ASSERT_EQ(shown["revisions"].size(), 2u);
  EXPECT_EQ(shown["revisions"][0]["signatory"], "A. Metrologist");
  EXPECT_EQ(shown["revisions"][0]["reason"], "");
  EXPECT_EQ(shown["revisions"][1]["signatory"], "B. Head");
  EXPECT_EQ(shown["revisions"][1]["reason"], "customer's address corrected");
  EXPECT_EQ(shown["revision"], 2);
  EXPECT_EQ(status_of(send(http::verb::get, "/api/v1/certificates/NO-SUCH")), 404);
  EXPECT_EQ(status_of(send(http::verb::post, "/api/v1/certificates/NO-SUCH/revisions",
                           json{{"signatory", "x"}, {"reason", "y"}}.dump())),
            404);
}

TEST_F(RecordsApi, RefusesACertificateForARunThatDidNotCompleteOrIsUnknown) {
  add_dut("SN-0001");
  record("run-failed", "SN-0001", "failed", "2026-01-10T10:00:00.000000Z", 2.5, 0.001, 1.0, 0.0004);
  record("run-no-dut", "", "completed", "2026-01-10T10:00:00.000000Z", 2.5, 0.001, 1.0, 0.0004);
  const HttpResponse failed = send(http::verb::post, "/api/v1/certificates",
                                   json{{"run", "run-failed"}, {"signatory", "A"}}.dump());
  EXPECT_EQ(status_of(failed), 409);
  EXPECT_NE(body_of(failed)["error"].get<std::string>().find("ended failed"), std::string::npos)
      << failed.body();
  EXPECT_EQ(status_of(send(http::verb::post, "/api/v1/certificates",
                           json{{"run", "run-no-dut"}, {"signatory", "A"}}.dump())),
            409);
  const HttpResponse unknown = send(http::verb::post, "/api/v1/certificates",
                                    json{{"run", "run-none"}, {"signatory", "A"}}.dump());
  EXPECT_EQ(status_of(unknown), 404);
  EXPECT_EQ(
      status_of(send(http::verb::post, "/api/v1/certificates",
                     json{{"run", "run-failed"}, {"signatory", "A"}, {"bench", "bench-b"}}.dump())),
      404);  // another bench's run of that id does not exist
  EXPECT_EQ(status_of(send(http::verb::post, "/api/v1/certificates", json{{"run", "x"}}.dump())),
            400);  // no signatory
  EXPECT_TRUE(store_->certificates_of(this_bench, "run-failed").empty());
}

// The store records a run at its start too: until its end is recorded the refusal says so,
// rather than that the run "ended running".
TEST_F(RecordsApi, ACertificateForARunRecordedOnlyAtItsStartSaysItsEndIsNotYetRecorded) {
  add_dut("SN-0001");
  record("run-started", "SN-0001", "running", "", 2.5, 0.001, 1.0, 0.0004);
  const HttpResponse early = send(http::verb::post, "/api/v1/certificates",
                                  json{{"run", "run-started"}, {"signatory", "A"}}.dump());
  EXPECT_EQ(status_of(early), 409);
  const std::string error = body_of(early)["error"];
  EXPECT_NE(error.find("has not yet recorded its end"), std::string::npos) << error;
  EXPECT_EQ(error.find("ended running"), std::string::npos) << error;
  record("run-started", "SN-0001", "completed", "2026-01-10T10:00:00.000000Z", 2.5, 0.001, 1.0,
         0.0004);
  EXPECT_EQ(status_of(send(http::verb::post, "/api/v1/certificates",
                           json{{"run", "run-started"}, {"signatory", "A"}}.dump())),
            201);
}

TEST_F(RecordsApi, AHistoryHasEveryCalibrationItsDriftAndTheLatestEn) {
  add_dut("SN-0001");
  // A year apart, then half a year: bias 2.500, 2.502, 2.503 V (U 0.002, u 0.001).
  record("run-1", "SN-0001", "completed", "2025-01-01T00:00:00.000000Z", 2.500, 0.002, 1.0, 0.0004);
  record("run-2", "SN-0001", "completed", "2026-01-01T06:00:00.000000Z", 2.502, 0.002, 1.0, 0.0004);
  record("run-x", "SN-0001", "aborted", "2026-03-01T00:00:00.000000Z", 9.0, 0.002, 9.0, 0.0004);
  record("run-3", "SN-0001", "completed", "2026-07-02T21:00:00.000000Z", 2.503, 0.002, 1.003,
         0.0004);
  const HttpResponse r = send(http::verb::get, "/api/v1/duts/SN-0001/history");
  ASSERT_EQ(status_of(r), 200) << r.body();
  const json h = body_of(r);
  ASSERT_EQ(h["calibrations"].size(), 3u);
  EXPECT_EQ(h["calibrations"][0]["run"], "run-1");
  EXPECT_EQ(h["calibrations"][2]["values"]["X"]["bias_v"]["U"], 0.002);
  EXPECT_EQ(h["calibrations"][2]["values"]["X"]["bias_v"]["k"], 2.0);
  EXPECT_FALSE(h["calibrations"][2]["values"]["X"].contains("additive_v"));
  EXPECT_EQ(h["axes"], json::array({"X"}));
  ASSERT_EQ(h["other_runs"].size(), 1u);
  EXPECT_EQ(h["other_runs"][0]["state"], "aborted");

  // The drift: 2025-01-01, +365.25 d, +547.875 d (t = 0, 1, 1.5 years), y = 2.500, 2.502, 2.503,
  // equal weights: slope = Sxy/Sxx about the mean, u = u_i / sqrt(Sxx).
  const double t[] = {0, 1, 1.5}, y[] = {2.500, 2.502, 2.503};
  const double mt = (t[0] + t[1] + t[2]) / 3, my = (y[0] + y[1] + y[2]) / 3;
  double sxx = 0, sxy = 0;
  for (int i = 0; i < 3; ++i) {
    sxx += (t[i] - mt) * (t[i] - mt);
    sxy += (t[i] - mt) * (y[i] - my);
  }
  const json& bias_drift = h["drift"]["X"]["bias_v"];
  EXPECT_NEAR(bias_drift["drift_per_year"].get<double>(), sxy / sxx, 1e-9) << bias_drift;
  EXPECT_NEAR(bias_drift["u_per_year"].get<double>(), 0.001 / std::sqrt(sxx), 1e-9);
  EXPECT_EQ(bias_drift["points"], 3);
  EXPECT_EQ(bias_drift["unit"], "V/year");

  // E_n of the latest against the previous: bias (2.503 - 2.502) / sqrt(2) / 0.002 agrees; the
  // scale factor (1.003 - 1.0) / (sqrt(2) 0.0004) does not.
  const json& a = h["agreement"];
  EXPECT_EQ(a["latest"]["run"], "run-3");
  EXPECT_EQ(a["previous"]["run"], "run-2");
  EXPECT_NEAR(a["axes"]["X"]["bias_v"]["en"].get<double>(), 0.001 / (std::sqrt(2.0) * 0.002), 1e-6);
  EXPECT_EQ(a["axes"]["X"]["bias_v"]["agrees"], true);
  EXPECT_NEAR(a["axes"]["X"]["scale_factor_v_per_g"]["en"].get<double>(),
              0.003 / (std::sqrt(2.0) * 0.0004), 1e-6);
  EXPECT_EQ(a["axes"]["X"]["scale_factor_v_per_g"]["agrees"], false);
}

TEST_F(RecordsApi, AHistoryOfOneCalibrationHasNoDriftAndNoEn) {
  add_dut("SN-0001");
  record("run-1", "SN-0001", "completed", "2025-01-01T00:00:00.000000Z", 2.5, 0.002, 1.0, 0.0004);
  const json h = body_of(send(http::verb::get, "/api/v1/duts/SN-0001/history"));
  EXPECT_EQ(h["calibrations"].size(), 1u);
  EXPECT_TRUE(h["drift"]["X"]["bias_v"]["drift_per_year"].is_null());
  EXPECT_EQ(h["drift"]["X"]["bias_v"]["not_determined"],
            "a drift needs at least 2 calibrations, there is 1");
  EXPECT_TRUE(h["agreement"].is_null());
}

// Doubles that a text form can get wrong: integral ones (they stay doubles), the smallest and
// largest, a sign on zero, those whose shortest digits are long, and bit patterns at random.
std::vector<double> awkward_doubles() {
  std::vector<double> v = {2.0,
                           -0.0,
                           0.0,
                           0.1 + 0.2,
                           1.0 / 3.0,
                           8.580001,
                           5e-324,
                           1e-300,
                           1e300,
                           1.7976931348623157e308,
                           2.2250738585072014e-308,
                           1e15,
                           1e16,
                           123456789012345678.0,
                           9007199254740993.0,
                           -1.5e-7,
                           1e-5,
                           0.0001,
                           0.00001234,
                           1e21,
                           1e22,
                           -2.5};
  std::mt19937_64 bits(22);
  while (v.size() < 400) {
    const std::uint64_t b = bits();
    double d = 0;
    std::memcpy(&d, &b, sizeof d);
    if (std::isfinite(d)) v.push_back(d);
  }
  return v;
}

bool same_double(double a, double b) { return std::memcmp(&a, &b, sizeof a) == 0; }

TEST_F(RecordsApi, AHistorysValuesReadBackAsTheExactDoublesTheStoreHolds) {
  add_dut("SN-0001");
  const std::vector<double> doubles = awkward_doubles();
  for (std::size_t i = 0; i + 4 <= doubles.size(); i += 4) {
    store::StoredRun run;
    run.bench_id = this_bench;
    run.run_id = "run-" + std::to_string(i / 4);
    run.dut_serial = "SN-0001";
    run.state = "completed";
    run.sequence_name = "quick-check";
    char ended[64];
    std::snprintf(ended, sizeof ended, "2026-01-01T00:%02zu:%02zu.000000Z", i / 4 / 60, i / 4 % 60);
    run.started_utc = run.ended_utc = ended;
    run.values = {
        {"tumble", "Y", "bias_v", doubles[i], doubles[i + 1], doubles[i + 2], doubles[i + 3]},
        {"tumble", "Z", "scale_factor_v_per_g", doubles[i + 3], std::nullopt, doubles[i],
         std::nullopt}};
    store_->record_run(run);
  }
  // What the store holds (SQLite keeps every bit of a double but the sign of a zero).
  const auto dut = store_->dut("SN-0001");
  const std::vector<store::RunHeadlines> recorded =
      store_->headlines_of("SN-0001", calbench::daemon::headline_value_names());
  ASSERT_EQ(recorded.size(), doubles.size() / 4);
  const HttpResponse r = send(http::verb::get, "/api/v1/duts/SN-0001/history");
  ASSERT_EQ(status_of(r), 200) << r.body();
  const json h = body_of(r);
  ASSERT_EQ(h["calibrations"].size(), recorded.size());
  EXPECT_EQ(h["axes"], json::array({"Y", "Z"}));
  const auto expect_number = [](const json& j, double expected, const std::string& where) {
    ASSERT_TRUE(j.is_number_float()) << where << ": " << j;
    EXPECT_TRUE(same_double(j.get<double>(), expected))
        << where << ": " << j << " read back, the store holds " << expected;
  };
  for (std::size_t c = 0; c < recorded.size(); ++c) {
    const std::string where = recorded[c].run_id;
    const json& row = h["calibrations"][c];
    ASSERT_EQ(row["run"], recorded[c].run_id);
    const json& bias = row["values"]["Y"]["bias_v"];
    expect_number(bias["value"], recorded[c].values[0].value, where + " Y bias value");
    expect_number(bias["u"], *recorded[c].values[0].u, where + " Y bias u");
    expect_number(bias["U"], *recorded[c].values[0].expanded_u, where + " Y bias U");
    expect_number(bias["k"], *recorded[c].values[0].k, where + " Y bias k");
    const json& scale = row["values"]["Z"]["scale_factor_v_per_g"];
    expect_number(scale["value"], recorded[c].values[1].value, where + " Z scale value");
    expect_number(scale["U"], *recorded[c].values[1].expanded_u, where + " Z scale U");
    EXPECT_TRUE(scale["u"].is_null() && scale["k"].is_null()) << scale;
    EXPECT_FALSE(row["values"].contains("X"));
    EXPECT_FALSE(row["values"]["Y"].contains("scale_factor_v_per_g"));
  }
  // The answer is the history's text, and that reads back as the history's tree.
  EXPECT_EQ(r.body(), calbench::daemon::dut_history_text(*dut, recorded) + "\n");
  EXPECT_EQ(h.dump(), calbench::daemon::dut_history_json(*dut, recorded).dump());
}

// Runs as headlines_of gives them, with what a text form must escape or leave out.
std::vector<store::RunHeadlines> awkward_runs() {
  const std::vector<double> doubles = awkward_doubles();
  const double nan = std::numeric_limits<double>::quiet_NaN();
  const double inf = std::numeric_limits<double>::infinity();
  std::vector<store::RunHeadlines> runs;
  const auto run = [&](std::string id, std::string state, std::string ended,
                       std::vector<store::CalibratedValue> values) {
    runs.push_back({"bench \"a\"\\b", std::move(id), std::move(state), "quick\tcheck\n",
                    "2025-01-01T00:00:00.000000Z", std::move(ended), runs.size() % 2 == 1,
                    std::move(values)});
  };
  run("run-1", "completed", "2025-01-01T00:00:00.000000Z",
      {{"tumble", "X", "bias_v", doubles[30], doubles[31], doubles[32], doubles[33]},
       {"tumble", "X", "scale_factor_v_per_g", 1.0, 0.5, 1.0, 2.0},
       {"tumble", "Z", "bias_v", nan, std::nullopt, inf, std::nullopt},
       {"paper", "X", "bias_v", 9.0, std::nullopt, std::nullopt, std::nullopt}});
  run("run-2 Prüfstand \xC3\xA9", "aborted", "2025-02-01T00:00:00.000000Z", {});
  run("run-3 \x01\x1F\x7F", "completed", "", {{"tumble", "Z", "bias_v", -0.0, 0.0, 0.0, 2.0}});
  run("run-4 \xFF\xFE invalid", "completed", "2025-06-01T12:00:00.000000Z",
      {{"tumble", "X", "bias_v", doubles[40], doubles[41], doubles[42], doubles[43]},
       {"tumble", "Z", "scale_factor_v_per_g", doubles[44], doubles[45], doubles[46],
        doubles[47]}});
  run("run-5", "completed", "2025-09-01T12:00:00.000000Z", {});
  return runs;
}

TEST(DutHistoryText, ReadsBackAsTheHistorysTreeWhateverItHolds) {
  using calbench::daemon::dut_history_json;
  using calbench::daemon::dut_history_text;
  const store::Dut dut{"SN \"1\"\\ ü", "Acme\n", "ACC-3", "", "Lab \x05", "\xC0 bad", ""};
  const std::vector<store::RunHeadlines> runs = awkward_runs();
  const auto tree_text = [](const json& j) {
    return j.dump(-1, ' ', false, json::error_handler_t::replace);
  };
  for (std::size_t n = 0; n <= runs.size(); ++n) {
    const std::vector<store::RunHeadlines> some(runs.begin(), runs.begin() + long(n));
    const std::string text = dut_history_text(dut, some);
    const json tree = dut_history_json(dut, some);
    json parsed;
    ASSERT_NO_THROW(parsed = json::parse(text)) << n << " runs: " << text;
    // Equal trees whose numbers are the same doubles of the same type: dumped, the same text.
    EXPECT_EQ(tree_text(parsed), tree_text(tree)) << n << " runs";
    EXPECT_EQ(text.find('\n'), std::string::npos);
  }
}

// The table calbenchd answers as text/plain is the table of its JSON answer, for any history:
// names to escape, bytes beyond ASCII and invalid UTF-8 (replaced in both), numbers that are no
// finite double.
TEST(DutHistoryTable, IsTheTableOfTheHistorysJsonWhateverItHolds) {
  const store::Dut dut{"SN \"1\"\\ ü", "Acme\n", "ACC-3", "", "Lab \x05", "\xC0 bad", ""};
  const std::vector<store::RunHeadlines> runs = awkward_runs();
  for (std::size_t n = 0; n <= runs.size(); ++n) {
    const std::vector<store::RunHeadlines> some(runs.begin(), runs.begin() + long(n));
    EXPECT_EQ(
        calbench::daemon::dut_history_table(dut, some),
        calbench::tables::history_table(json::parse(calbench::daemon::dut_history_text(dut, some))))
        << n << " runs";
  }
}

TEST_F(RecordsApi, AHistoryAskedForAsTextPlainIsItsTable) {
  add_dut("SN-0001");
  record("run-1", "SN-0001", "completed", "2025-01-01T00:00:00.000000Z", 2.500, 0.002, 1.0, 0.0004);
  record("run-2", "SN-0001", "completed", "2026-01-01T06:00:00.000000Z", 2.502, 0.002, 1.0, 0.0004);
  const auto get = [&](const std::string& target, const char* accept) {
    HttpRequest req{http::verb::get, target, 11};
    if (accept != nullptr) req.set(http::field::accept, accept);
    const auto segments = calbench::daemon::split_path(calbench::daemon::path_of(target));
    return calbench::daemon::records_request(store_, this_bench, req, *segments);
  };
  const HttpResponse as_json = get("/api/v1/duts/SN-0001/history", nullptr);
  ASSERT_EQ(status_of(as_json), 200);
  EXPECT_EQ(as_json[http::field::content_type], "application/json");
  const std::string table = calbench::tables::history_table(body_of(as_json));
  ASSERT_NE(table.find("run-2"), std::string::npos) << table;
  // Which Accept headers get the table, and which the JSON.
  const std::vector<std::pair<const char*, bool>> accepts = {
      {"text/plain", true},
      {"TEXT/Plain; charset=utf-8", true},
      {"text/plain;q=0.5, application/json;q=0.4", true},
      {"application/json;q=0.1, text/plain", true},
      {"text/*", true},
      {"text/plain, */*;q=0.5", true},
      {"text/*;q=0.1, application/json;q=0", true},
      {"application/json, text/plain;q=0.5", false},
      {"text/plain, application/json", false},
      {"text/plain;q=0.5, */*", false},
      {"text/plain;q=0.5, application/*", false},
      {"application/*, text/plain", false},
      {"text/plain;q=0", false},
      {"text/plain;q=bogus", false},
      {"text/plain;q=1.5", false},
      {"*/*", false},
      {"text/html", false},
      {"", false},
  };
  for (const auto& [accept, wants_table] : accepts) {
    const HttpResponse r = get("/api/v1/duts/SN-0001/history", accept);
    ASSERT_EQ(status_of(r), 200) << accept;
    if (wants_table) {
      EXPECT_EQ(r[http::field::content_type], "text/plain; charset=utf-8") << accept;
      EXPECT_EQ(r.body(), table) << accept;
    } else {
      EXPECT_EQ(r[http::field::content_type], "application/json") << accept;
      EXPECT_EQ(r.body(), as_json.body()) << accept;
    }
  }
  // Two Accept fields are one list.
  HttpRequest two{http::verb::get, "/api/v1/duts/SN-0001/history", 11};
  two.insert(http::field::accept, "application/json;q=0.2");
  two.insert(http::field::accept, "text/plain");
  const auto segments = calbench::daemon::split_path("/api/v1/duts/SN-0001/history");
  const HttpResponse from_two =
      calbench::daemon::records_request(store_, this_bench, two, *segments);
  EXPECT_EQ(from_two[http::field::content_type], "text/plain; charset=utf-8");
  EXPECT_EQ(from_two[http::field::vary], "Accept");
  EXPECT_EQ(as_json[http::field::vary], "Accept");
  // Errors stay JSON.
  const HttpResponse unknown = get("/api/v1/duts/SN-9999/history", "text/plain");
  EXPECT_EQ(status_of(unknown), 404);
  EXPECT_TRUE(body_of(unknown).contains("error"));
}

TEST(RecordsApiWithoutStore, AnswersEveryRecordsRequestWith503) {
  HttpRequest req{http::verb::get, "/api/v1/duts", 11};
  const auto segments = calbench::daemon::split_path("/api/v1/duts");
  const HttpResponse r = calbench::daemon::records_request(nullptr, this_bench, req, *segments);
  EXPECT_EQ(r.result_int(), 503);
  EXPECT_NE(r.body().find("no record store"), std::string::npos);
}

TEST(UnixSecondsOf, ReadsTheStoresTimesAndNothingElse) {
  using calbench::daemon::unix_seconds_of;
  EXPECT_EQ(unix_seconds_of("1970-01-01T00:00:00Z"), 0.0);
  EXPECT_EQ(unix_seconds_of("2026-12-24T12:07:35Z"), 1798114055.0);
  EXPECT_NEAR(*unix_seconds_of("2026-12-24T12:07:35.250000Z"), 1798114055.25, 1e-6);
  EXPECT_FALSE(unix_seconds_of("2026-02-30T00:00:00Z"));
  EXPECT_FALSE(unix_seconds_of("2026-12-24 12:07:35Z"));
  EXPECT_FALSE(unix_seconds_of("2026-12-24T12:07:35"));
  EXPECT_FALSE(unix_seconds_of(""));
}

TEST(PercentDecoded, DecodesEscapesAndRefusesBrokenOnes) {
  using calbench::daemon::percent_decoded;
  EXPECT_EQ(percent_decoded("SN%200042%2fB"), "SN 0042/B");
  EXPECT_EQ(percent_decoded("plain"), "plain");
  EXPECT_FALSE(percent_decoded("bad%2"));
  EXPECT_FALSE(percent_decoded("bad%"));
  EXPECT_FALSE(percent_decoded("bad%zz"));
  EXPECT_FALSE(percent_decoded("nul%00"));
}

}  // namespace
