// The meters' own calibration certificates end to end (issue 23 item 5), on the real
// calbench-sim, calbenchd and calbench on loopback with the default SQLite store: the assets'
// stated U and k replace the data sheet in every model's budget, run.json records which
// certificate fed it (so `calbench calibrate --run` gives the same budget without the store),
// the report cites the certificates, and once the lab issues the run's certificate the report
// is that certificate, filled from the store. A stated uncertainty the budget cannot read is
// refused at submission with its pointer.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <chrono>
#include <cstdlib>
#include <thread>

#include "bench_processes.hpp"
#include "calbench/store/record_store.hpp"
#include "test_time.hpp"

namespace calbench::testing {
namespace {

using nlohmann::json;

json bench_with_meter_assets(const std::string& name) {
  json bench = read_json(source_dir / "config" / "sim-bench.json");
  bench["name"] = name;
  bench["meters"][0]["asset"] = "DMM-X-7";
  bench["meters"][1]["asset"] = "DMM-Y-7";
  bench["meters"][2]["asset"] = "DMM-Z-7";
  return bench;
}

// A meter's certificate stating the 10 V range: U = reading_fraction |reading| + 2e-6 range, k.
json stated(double reading_fraction, double k) {
  return {{"source", "Volt Lab, DC voltage, 10 V range"},
          {"terms",
           {{"dc_voltage", json::array({{{"range_v", 10},
                                         {"reading_fraction", reading_fraction},
                                         {"range_fraction", 2e-6},
                                         {"k", k}}})}}}};
}

void put_meters(const std::string& location, const json& z_stated) {
  const auto s = store::open_record_store(location);
  s->put_asset({"DMM-X-7", "meter", "HP", "34401A", "3146A00071", "VL-2026-0101", "2026-06-01",
                "2099-06-01", stated(1.2e-5, 2), ""});
  s->put_asset({"DMM-Y-7", "meter", "HP", "34401A", "3146A00072", "VL-2026-0102", "2026-06-01",
                "2099-06-01", stated(1.2e-5, 2), ""});
  s->put_asset({"DMM-Z-7", "meter", "Agilent", "34401A", "MY4100073", "VL-2026-0103", "2026-06-01",
                "2099-06-01", z_stated, ""});
}

json quick_check_of(const std::string& serial) {
  json body = read_json(source_dir / "sequences" / "quick-check.json");
  body["metadata"]["dut"] = {{"serial", serial},
                             {"register",
                              {{"manufacturer", "Analog Devices"},
                               {"model", "ADXL335"},
                               {"customer", "Acme Sensors Ltd"}}}};
  return body;
}

int run_cli(const std::string& args, std::string* output = nullptr) {
  const fs::path out =
      fs::temp_directory_path() / ("calbench-cert-output-" + std::to_string(::getpid()) + ".txt");
  const int status = std::system(
      ((bin_dir / "calbench").string() + " " + args + " >" + out.string() + " 2>&1").c_str());
  if (output) *output = slurp(out);
  fs::remove(out);
  return WIFEXITED(status) ? WEXITSTATUS(status) : -1;
}

// Every contribution of every budget of calibration.json whose source starts with `prefix`.
void collect(const json& j, const std::string& prefix, std::vector<json>& out) {
  if (j.is_object()) {
    if (j.contains("source") && j["source"].is_string() && j.contains("distribution") &&
        j["source"].get<std::string>().rfind(prefix, 0) == 0)
      out.push_back(j);
    for (const auto& [key, value] : j.items()) collect(value, prefix, out);
  } else if (j.is_array()) {
    for (const json& value : j) collect(value, prefix, out);
  }
}

TEST(EquipmentCertificates,
     TheMetersCertificatesFeedEveryBudgetAndTheIssuedReportIsTheCertificate) {
  BenchProcesses bench("equipment-certificates", 0, bench_with_meter_assets("bench-cert"));
  const std::string location = (bench.data_dir() / "records.sqlite").string();
  bench.start_daemon();
  // The Z meter's certificate has the largest U: every meter's budget rows use it.
  put_meters(location, stated(2.0e-5, 2));
  const auto r = bench.api().post("/api/v1/runs", quick_check_of("SN-CERT-1").dump());
  ASSERT_EQ(r.status, 201) << r.body;
  const std::string id = json::parse(r.body).at("id");
  ASSERT_EQ(bench.wait_for_end(id), "completed") << slurp(bench.dir() / "daemon.log");
  const fs::path dir = bench.run_dir(id);

  // run.json: which certificate fed the budget, with its stated uncertainty (new keys).
  const json run = read_json(dir / "run.json");
  const json& x = run["equipment"]["instruments"]["dmm-x"];
  EXPECT_EQ(x["certificate_number"], "VL-2026-0101") << run["equipment"].dump();
  EXPECT_EQ(x["stated_uncertainty"], stated(1.2e-5, 2));
  for (const char* meter : {"dmm-x", "dmm-y", "dmm-z"})
    EXPECT_EQ(run["equipment"]["instruments"][meter]["budget_uses_certificate"], true) << meter;

  // Every model's meter gain row: the certificate's U / k, normal, the certificates cited.
  const json calibration = read_json(dir / "calibration.json");
  std::vector<json> gain_rows;
  collect(calibration, "meter gain", gain_rows);
  ASSERT_FALSE(gain_rows.empty()) << calibration.dump().substr(0, 2000);
  for (const json& row : gain_rows) {
    SCOPED_TRACE(row.dump());
    EXPECT_EQ(row["distribution"], "normal");
    EXPECT_NEAR(row["value"].get<double>(), 2.0e-5 / 2, 1e-15);
    EXPECT_NE(row["source"].get<std::string>().find("VL-2026-0103"), std::string::npos);
    EXPECT_NE(row["source"].get<std::string>().find("k = 2"), std::string::npos);
  }

  // Without the store: calbench calibrate with the run's run.json gives the same calibration.
  const fs::path again = bench.dir() / "again.json";
  fs::rename(location, bench.dir() / "records-away.sqlite");
  std::string output;
  ASSERT_EQ(run_cli("calibrate " + (dir / "readings.csv").string() + " --run " +
                        (dir / "run.json").string() + " --json " + again.string(),
                    &output),
            0)
      << output;
  EXPECT_EQ(read_json(again), calibration);
  fs::rename(bench.dir() / "records-away.sqlite", location);

  // The draft cites each meter's certificate, its U and k and its due date.
  auto page = bench.api().get("/api/v1/runs/" + id + "/report");
  ASSERT_EQ(page.status, 200);
  EXPECT_NE(page.body.find("DRAFT, not a certificate"), std::string::npos);
  EXPECT_NE(page.body.find("VL-2026-0102"), std::string::npos);
  EXPECT_NE(page.body.find("U = 0.002 % of reading + 0.0002 % of range, k = 2 (10 V range)"),
            std::string::npos);
  EXPECT_NE(page.body.find("2099-06-01"), std::string::npos);

  // The lab issues the certificate: the report is now that certificate, from the store.
  // The store writer records the run on its own thread after the run's end: until it has, the
  // store does not know the run (404).
  const auto deadline =
      std::chrono::steady_clock::now() + test_support::within(std::chrono::seconds(30));
  auto issued = bench.api().post("/api/v1/certificates",
                                 json{{"run", id}, {"signatory", "Dr. A. Quality"}}.dump());
  while (issued.status == 404 && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
    issued = bench.api().post("/api/v1/certificates",
                              json{{"run", id}, {"signatory", "Dr. A. Quality"}}.dump());
  }
  ASSERT_EQ(issued.status, 201) << issued.body;
  const std::string number = json::parse(issued.body)["revisions"].back()["number"];
  page = bench.api().get("/api/v1/runs/" + id + "/report");
  ASSERT_EQ(page.status, 200);
  EXPECT_EQ(page.body.find("DRAFT, not a certificate"), std::string::npos);
  for (const std::string& text :
       {"Calibration certificate " + number + ", revision 1", std::string("Dr. A. Quality"),
        std::string("Analog Devices"), std::string("ADXL335"), std::string("SN-CERT-1"),
        std::string("Acme Sensors Ltd"), std::string("Agilent 34401A s/n MY4100073"),
        std::string("VL-2026-0103")})
    EXPECT_NE(page.body.find(text), std::string::npos) << text;
  // The run's own report.html stays the draft it was written as.
  EXPECT_NE(slurp(dir / "report.html").find("DRAFT, not a certificate"), std::string::npos);
  EXPECT_EQ(bench.stop_daemon(), 0);
}

TEST(EquipmentCertificates, AStatedUncertaintyTheBudgetCannotReadIsRefusedWithItsPointer) {
  BenchProcesses bench("equipment-bad-certificate", 0, bench_with_meter_assets("bench-bad-cert"));
  bench.start_daemon();
  json bad = stated(2.0e-5, 2);
  bad["terms"]["dc_voltage"][0]["k"] = 0;
  put_meters((bench.data_dir() / "records.sqlite").string(), bad);
  const auto r = bench.api().post("/api/v1/runs", quick_check_of("SN-CERT-2").dump());
  ASSERT_EQ(r.status, 400) << r.body;
  const json answer = json::parse(r.body);
  EXPECT_EQ(answer["errors"][0]["pointer"], "/meters/2/asset") << r.body;
  const std::string reason = answer["errors"][0]["reason"];
  EXPECT_NE(reason.find("asset \"DMM-Z-7\": /stated_uncertainty/terms/dc_voltage/0/k"),
            std::string::npos)
      << reason;
  EXPECT_EQ(bench.stop_daemon(), 0);
}

}  // namespace
}  // namespace calbench::testing
