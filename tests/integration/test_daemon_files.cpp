// What calbenchd leaves on the disk and shows of the bench, with the real executables: the
// wire log streamed to DIR/wire.log, run files without secrets and with private modes, the
// bench probed before the first run.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <regex>
#include <sstream>

#include "bench_processes.hpp"

namespace calbench::testing {
namespace {

using nlohmann::json;

const fs::path quick_sequence = source_dir / "sequences" / "quick-check.json";

unsigned mode_of(const fs::path& p) {
  struct stat st {};
  EXPECT_EQ(::stat(p.c_str(), &st), 0) << p;
  return st.st_mode & 0777;
}

std::string wait_for_end(const cli::ApiClient& api, const std::string& id) {
  std::string state;
  api.follow_events([&](const std::string& type, const std::string& data) {
    if (type != "state") return true;
    const json e = json::parse(data);
    const std::string s = e.value("state", "");
    if (e.value("run", "") == id &&
        (s == "completed" || s == "aborted" || s == "failed" || s == "interrupted")) {
      state = s;
      return false;
    }
    return true;
  });
  return state;
}

TEST(DaemonFiles, WireLogIsOnDiskAndRunFilesArePrivateAndCarryNoToken) {
  json config = read_json(source_dir / "config" / "sim-bench.json");
  const std::string token = "it-5ecr3t-token-0123456789abcdef";
  config["daemon"] = {{"token", token}};
  BenchProcesses bench("daemon-files", 0.0, config);
  const cli::ApiClient api(bench.url(), token);
  const auto posted = api.post("/api/v1/runs", slurp(quick_sequence));
  ASSERT_EQ(posted.status, 201) << posted.body;
  const std::string id = json::parse(posted.body).at("id");
  ASSERT_EQ(wait_for_end(api, id), "completed") << slurp(bench.dir() / "daemon.log");

  // Every exchange of the run, in the wire-log line format, in DIR/wire.log.
  const fs::path wire = bench.data_dir() / "wire.log";
  ASSERT_TRUE(fs::exists(wire));
  EXPECT_EQ(mode_of(wire), 0640u);
  std::istringstream lines(slurp(wire));
  const std::regex format(R"(\d{4}-\d\d-\d\dT\d\d:\d\d:\d\d\.\d{6}Z [^ ]+ [<>!] .*)");
  std::size_t count = 0, sent = 0, received = 0;
  for (std::string line; std::getline(lines, line); ++count) {
    ASSERT_TRUE(std::regex_match(line, format)) << line;
    if (line.find(" dmm-x > ") != std::string::npos) ++sent;
    if (line.find(" dmm-x < ") != std::string::npos) ++received;
  }
  EXPECT_GE(sent, 18u);  // at least one command per position
  EXPECT_GE(received, 18u);
  EXPECT_EQ(slurp(wire).find(token), std::string::npos);

  // No file of the run, nor the log, holds the token; the run's files are private.
  EXPECT_EQ(mode_of(bench.data_dir() / "runs"), 0750u);
  EXPECT_EQ(mode_of(bench.run_dir(id)), 0750u);
  const json run = read_json(bench.run_dir(id) / "run.json");
  EXPECT_EQ(run["bench"]["daemon"]["token"], "<redacted>");
  std::size_t files = 0;
  for (const auto& entry : fs::directory_iterator(bench.run_dir(id))) {
    ++files;
    EXPECT_EQ(slurp(entry.path()).find(token), std::string::npos) << entry.path();
    EXPECT_EQ(mode_of(entry.path()), 0640u) << entry.path();
  }
  EXPECT_GE(files, 5u);  // run.json, journal.jsonl, readings.csv, calibration.json, report.html
  EXPECT_EQ(slurp(bench.dir() / "daemon.log").find(token), std::string::npos);
}

TEST(DaemonFiles, TheBenchIsProbedBeforeTheFirstRun) {
  BenchProcesses bench("bench-probe", 0.0);
  const auto r = bench.api().get("/api/v1/bench");
  ASSERT_EQ(r.status, 200) << r.body;
  const json status = json::parse(r.body);
  ASSERT_EQ(status["instruments"].size(), 5u) << r.body;
  for (const json& i : status["instruments"]) {
    EXPECT_TRUE(i["connected"].get<bool>()) << i.dump();
    if (i["kind"] == "meter") {
      EXPECT_NE(i["identity"].get<std::string>().find("34401A"), std::string::npos) << i.dump();
    } else {
      EXPECT_TRUE(i["position_deg"].is_number()) << i.dump();
    }
  }
  EXPECT_TRUE(status["probed"].is_string()) << r.body;
  EXPECT_TRUE(status["campaign"].is_null());
}

}  // namespace
}  // namespace calbench::testing
