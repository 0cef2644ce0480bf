// The lab's records end to end: the real calbench against the real calbenchd and calbench-sim
// on loopback. A DUT registered, two quick-check calibrations naming it recorded by the daemon's
// store, a certificate issued and re-issued, the history with both runs and E_n; and the bad
// input each with its clear error: an unknown DUT, a duplicate serial, a certificate for a run
// that failed. The history as calbenchd lays it out, and as calbench lays out a daemon's JSON.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <netinet/in.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <regex>
#include <string>
#include <thread>

#include "bench_processes.hpp"
#include "loopback_listener.hpp"
#include "test_time.hpp"

namespace calbench::testing {
namespace {

using nlohmann::json;

struct CliResult {
  int exit_code = -1;
  std::string out, err;
};

// Runs calbench against `bench` (its URL, or `server`, and its token file), nothing of the
// caller's CALBENCH_*.
CliResult calbench(const BenchProcesses& bench, const std::string& args,
                   const std::string& server = "") {
  static int counter = 0;
  const fs::path base = bench.dir() / ("cli-" + std::to_string(++counter));
  const std::string command = "env -u CALBENCH_SERVER -u CALBENCH_DATA_DIR -u CALBENCH_TOKEN " +
                              (bin_dir / "calbench").string() + " " + args + " --server " +
                              (server.empty() ? bench.url() : server) + " --data-dir " +
                              bench.data_dir().string() + " >" + base.string() + ".out 2>" +
                              base.string() + ".err </dev/null";
  const int status = std::system(command.c_str());
  return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(base.string() + ".out"),
          slurp(base.string() + ".err")};
}

// A daemon that answers every request with `body` as JSON, as a calbenchd built before the
// history's text/plain table does: one connection on a loopback port of its own, the request it
// read kept.
class JsonOnlyDaemon {
 public:
  explicit JsonOnlyDaemon(std::string body) : body_(std::move(body)) {
    thread_ = std::thread([this] { answer_one(); });
  }
  ~JsonOnlyDaemon() {
    listener_.shut_down();
    if (thread_.joinable()) thread_.join();
  }
  std::string url() const { return listener_.url(); }
  // The request's head, once it has been answered.
  std::string request() {
    if (thread_.joinable()) thread_.join();
    return request_;
  }

 private:
  void answer_one() {
    const int connection = listener_.accept();
    if (connection < 0) return;
    char buffer[4096];
    while (request_.find("\r\n\r\n") == std::string::npos) {
      const ssize_t n = ::read(connection, buffer, sizeof buffer);
      if (n <= 0) break;
      request_.append(buffer, std::size_t(n));
    }
    const std::string answer =
        "HTTP/1.1 200 OK\r\nContent-Type: application/json\r\n"
        "Content-Length: " +
        std::to_string(body_.size()) + "\r\nConnection: close\r\n\r\n" + body_;
    for (std::size_t sent = 0; sent < answer.size();) {
      const ssize_t n = ::write(connection, answer.data() + sent, answer.size() - sent);
      if (n <= 0) break;
      sent += std::size_t(n);
    }
    ::close(connection);
  }

  const std::string body_;
  LoopbackListener listener_;
  std::thread thread_;
  std::string request_;
};

// quick-check.json naming `serial` as its DUT.
fs::path sequence_naming(const BenchProcesses& bench, const std::string& serial) {
  json q = read_json(source_dir / "sequences" / "quick-check.json");
  q["metadata"]["dut"] = {{"serial", serial}};
  const fs::path path = bench.dir() / ("quick-check-" + serial + ".json");
  std::ofstream(path) << q.dump(2);
  return path;
}

// The store sink records a run off the engine's thread when it starts and after its end: wait
// (bounded) until the DUT's runs include `run_id` in the state it ended in.
bool wait_until_recorded(const BenchProcesses& bench, const std::string& serial,
                         const std::string& run_id) {
  const auto deadline =
      std::chrono::steady_clock::now() + test_support::within(std::chrono::seconds(30));
  while (std::chrono::steady_clock::now() < deadline) {
    const auto r = bench.api().get("/api/v1/duts/" + serial);
    if (r.status == 200) {
      const json dut = json::parse(r.body);
      for (const json& run : dut["runs"])
        if (run["run"] == run_id && run["state"] != "running") return true;
    }
    std::this_thread::sleep_for(std::chrono::milliseconds(50));
  }
  return false;
}

json bench_with_short_meter_timeouts() {
  json config = read_json(source_dir / "config" / "sim-bench.json");
  for (auto& m : config["meters"]) m["timeout_s"] = 1;
  return config;
}

TEST(RecordsCli, ADutsCalibrationsCertificateAndHistory) {
  BenchProcesses bench("records-cli", 0.0, bench_with_short_meter_timeouts());
  const std::string serial = "SN-IT-0042";

  const CliResult added =
      calbench(bench, "dut add " + serial + " --manufacturer Acme --model ACC-3 --customer Lab-B");
  ASSERT_EQ(added.exit_code, 0) << added.out << added.err;
  EXPECT_NE(added.out.find("registered DUT " + serial), std::string::npos) << added.out;

  // A duplicate serial: exit 1, the message names the DUT and what it is.
  const CliResult duplicate = calbench(bench, "dut add " + serial + " --model Other");
  EXPECT_EQ(duplicate.exit_code, 1);
  EXPECT_NE(
      duplicate.err.find("a DUT with serial " + serial + " is registered already (Acme ACC-3"),
      std::string::npos)
      << duplicate.err;

  // An unknown DUT in a sequence: refused before anything runs, naming it.
  const CliResult unknown_run =
      calbench(bench, "run " + sequence_naming(bench, "SN-IT-NONE").string());
  EXPECT_EQ(unknown_run.exit_code, 2) << unknown_run.out << unknown_run.err;
  EXPECT_NE(unknown_run.err.find("SN-IT-NONE"), std::string::npos) << unknown_run.err;
  EXPECT_NE(unknown_run.err.find("calbench dut add"), std::string::npos) << unknown_run.err;
  const CliResult unknown_history = calbench(bench, "history SN-IT-NONE");
  EXPECT_EQ(unknown_history.exit_code, 2);
  EXPECT_NE(unknown_history.err.find("no DUT with serial SN-IT-NONE is registered"),
            std::string::npos)
      << unknown_history.err;

  // Two calibrations of the DUT.
  const fs::path sequence = sequence_naming(bench, serial);
  const std::string first = bench.submit(sequence);
  ASSERT_EQ(bench.wait_for_end(first), "completed");
  const std::string second = bench.submit(sequence);
  ASSERT_EQ(bench.wait_for_end(second), "completed");
  ASSERT_TRUE(wait_until_recorded(bench, serial, first));
  ASSERT_TRUE(wait_until_recorded(bench, serial, second));

  // A certificate for the second, then its re-issue.
  const CliResult issued =
      calbench(bench, "certificate issue " + second + " --signatory 'A. Metrologist'");
  ASSERT_EQ(issued.exit_code, 0) << issued.out << issued.err;
  std::smatch m;
  ASSERT_TRUE(
      std::regex_search(issued.out, m, std::regex("issued certificate (\\S+): run " + second)))
      << issued.out;
  const std::string number = m[1];
  const CliResult twice = calbench(bench, "certificate issue " + second + " --signatory X");
  EXPECT_EQ(twice.exit_code, 1);
  EXPECT_NE(twice.err.find("has certificate " + number + " already"), std::string::npos)
      << twice.err;
  const CliResult reissued =
      calbench(bench, "certificate reissue " + number +
                          " --signatory 'B. Head' --reason 'customer address corrected'");
  ASSERT_EQ(reissued.exit_code, 0) << reissued.out << reissued.err;
  const CliResult shown = calbench(bench, "certificate show " + number);
  ASSERT_EQ(shown.exit_code, 0) << shown.err;
  EXPECT_TRUE(std::regex_search(shown.out, std::regex("\n1 +\\S+Z +A\\. Metrologist\n")))
      << shown.out;
  EXPECT_TRUE(std::regex_search(shown.out,
                                std::regex("\n2 +\\S+Z +B\\. Head +customer address corrected\n")))
      << shown.out;
  const json certificate = json::parse(bench.api().get("/api/v1/certificates/" + number).body);
  EXPECT_EQ(certificate["dut"], serial);
  EXPECT_EQ(certificate["revisions"].size(), 2u);

  // The history: both runs, the drift, the E_n of the second against the first.
  const CliResult history = calbench(bench, "history " + serial);
  ASSERT_EQ(history.exit_code, 0) << history.err;
  EXPECT_NE(history.out.find(serial + " (Acme ACC-3, customer Lab-B): 2 calibrations"),
            std::string::npos)
      << history.out;
  EXPECT_NE(history.out.find(first), std::string::npos);
  EXPECT_NE(history.out.find(second), std::string::npos);
  EXPECT_NE(history.out.find("drift per year"), std::string::npos);
  EXPECT_NE(history.out.find("latest (" + second), std::string::npos) << history.out;
  EXPECT_TRUE(std::regex_search(history.out, std::regex("\nX +E_n = [+-][0-9.]+: ")))
      << history.out;
  // From a daemon that answers JSON whatever calbench asks for (one built before the table),
  // calbench lays the JSON out itself: the same text as calbenchd's table.
  {
    const auto answer = bench.api().get("/api/v1/duts/" + serial + "/history");
    ASSERT_EQ(answer.status, 200);
    JsonOnlyDaemon old_daemon(answer.body);
    const CliResult from_json = calbench(bench, "history " + serial, old_daemon.url());
    ASSERT_EQ(from_json.exit_code, 0) << from_json.err;
    EXPECT_EQ(from_json.out, history.out);
    const std::string request = old_daemon.request();
    EXPECT_NE(request.find("\r\nAccept: text/plain\r\n"), std::string::npos) << request;
  }
  // The JSON's E_n is the values' own: (x2 - x1) / sqrt(U1^2 + U2^2).
  const CliResult as_json = calbench(bench, "history " + serial + " --json");
  ASSERT_EQ(as_json.exit_code, 0);
  const json h = json::parse(as_json.out);
  ASSERT_EQ(h["calibrations"].size(), 2u);
  EXPECT_EQ(h["calibrations"][0]["run"], first);
  EXPECT_EQ(h["agreement"]["latest"]["run"], second);
  for (const char* axis : {"X", "Y", "Z"})
    for (const char* quantity : {"bias_v", "scale_factor_v_per_g"}) {
      const json a = h["calibrations"][0]["values"][axis][quantity];
      const json b = h["calibrations"][1]["values"][axis][quantity];
      ASSERT_TRUE(a["U"].is_number() && b["U"].is_number()) << axis << " " << quantity;
      const double en = (b["value"].get<double>() - a["value"].get<double>()) /
                        std::hypot(a["U"].get<double>(), b["U"].get<double>());
      const json& got = h["agreement"]["axes"][axis][quantity];
      EXPECT_NEAR(got["en"].get<double>(), en, 1e-9) << axis << " " << quantity;
      EXPECT_EQ(got["agrees"], std::abs(en) <= 1.0);
      EXPECT_TRUE(h["drift"][axis][quantity]["drift_per_year"].is_number());
      EXPECT_TRUE(h["drift"][axis][quantity]["u_per_year"].is_number());
    }

  // A run that fails (dmm-z silent for good after some positions) is no calibration and gets
  // no certificate.
  const json fault = bench.control({{"op", "add_fault"},
                                    {"fault",
                                     {{"target", "dmm-z"},
                                      {"kind", "silence"},
                                      {"when", {{"after_requests", 33}}},
                                      {"count", 0}}}});
  ASSERT_TRUE(fault.value("ok", false)) << fault.dump();
  const std::string failed = bench.submit(sequence);
  ASSERT_EQ(bench.wait_for_end(failed), "failed");
  ASSERT_TRUE(wait_until_recorded(bench, serial, failed));
  const CliResult refused = calbench(bench, "certificate issue " + failed + " --signatory X");
  EXPECT_EQ(refused.exit_code, 1);
  EXPECT_NE(refused.err.find("run " + failed +
                             " ended failed: only a completed calibration can be issued a "
                             "certificate"),
            std::string::npos)
      << refused.err;
  const CliResult after = calbench(bench, "history " + serial);
  EXPECT_NE(after.out.find(": 2 calibrations"), std::string::npos) << after.out;
  EXPECT_NE(after.out.find(failed + " (failed)"), std::string::npos) << after.out;
  const CliResult not_a_run =
      calbench(bench, "certificate issue 20990101T000000Z-0000 --signatory X");
  EXPECT_EQ(not_a_run.exit_code, 2);
  EXPECT_NE(not_a_run.err.find("is not in the record store"), std::string::npos) << not_a_run.err;
}

TEST(RecordsCli, AssetsWithTheirDueDates) {
  BenchProcesses bench("records-cli-assets", 0.0);
  const CliResult expired =
      calbench(bench,
               "asset add LAB-DMM-07 --kind meter --manufacturer Agilent --model 34401A "
               "--certificate C-2024-311 --issued 2024-03-01 --due 2025-03-01");
  ASSERT_EQ(expired.exit_code, 0) << expired.err;
  EXPECT_NE(expired.out.find("PAST DUE"), std::string::npos) << expired.out;
  ASSERT_EQ(calbench(bench, "asset add LAB-STAGE-1 --kind stage --due 2999-01-01").exit_code, 0);
  const CliResult again = calbench(bench, "asset add LAB-DMM-07 --kind meter --due 2030-01-01");
  EXPECT_EQ(again.exit_code, 1);
  EXPECT_NE(again.err.find("asset LAB-DMM-07 is registered already (certificate C-2024-311"),
            std::string::npos)
      << again.err;
  const CliResult bad = calbench(bench, "asset add LAB-X --kind meter --due 2030-02-30");
  EXPECT_EQ(bad.exit_code, 2);
  EXPECT_NE(bad.err.find("/due_date: must be a calendar date YYYY-MM-DD"), std::string::npos)
      << bad.err;
  const CliResult renewed = calbench(bench,
                                     "asset add LAB-DMM-07 --kind meter --manufacturer Agilent "
                                     "--model 34401A --certificate C-2025-120 --issued 2025-02-20 "
                                     "--due 2999-02-20 --replace");
  ASSERT_EQ(renewed.exit_code, 0) << renewed.err;
  EXPECT_NE(renewed.out.find("replaced asset LAB-DMM-07"), std::string::npos) << renewed.out;
  const CliResult listed = calbench(bench, "asset list");
  ASSERT_EQ(listed.exit_code, 0);
  EXPECT_TRUE(
      std::regex_search(listed.out, std::regex("\nLAB-DMM-07 +meter +Agilent 34401A +C-2025-120 +"
                                               "2025-02-20 +2999-02-20 +due in [0-9]+ days\n")))
      << listed.out;
  EXPECT_EQ(calbench(bench, "asset show LAB-NONE").exit_code, 2);
}

}  // namespace
}  // namespace calbench::testing
