// calbenchd for operators and systemd (issue 12 §2): the runs' lifecycle in the log, STATUS=
// and WATCHDOG=1 through a NOTIFY_SOCKET the test binds, the run queue over HTTP.
#include <gtest/gtest.h>
#include <poll.h>
#include <stdlib.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <unistd.h>

#include <atomic>
#include <cmath>
#include <mutex>
#include <optional>
#include <regex>
#include <sstream>
#include <thread>

#include "bench_processes.hpp"

namespace calbench::testing {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;

// A unix datagram socket where calbenchd's sd_notify() lands (as systemd's would), read on a
// thread of its own: a full socket would block the daemon's sender.
class NotifySocket {
 public:
  explicit NotifySocket(const fs::path& path) : path_(path) {
    fs::remove(path_);
    fd_ = ::socket(AF_UNIX, SOCK_DGRAM | SOCK_CLOEXEC, 0);
    sockaddr_un address{};
    address.sun_family = AF_UNIX;
    std::snprintf(address.sun_path, sizeof address.sun_path, "%s", path_.c_str());
    if (::bind(fd_, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0)
      throw std::runtime_error("bind " + path_.string());
    reader_ = std::thread([this] {
      while (!stop_) {
        pollfd p{fd_, POLLIN, 0};
        if (::poll(&p, 1, 100) <= 0) continue;
        char buf[4096];
        const ssize_t n = ::recv(fd_, buf, sizeof buf, 0);
        if (n <= 0) continue;
        std::lock_guard lock(mutex_);
        messages_.push_back({std::chrono::steady_clock::now(), std::string(buf, std::size_t(n))});
      }
    });
  }
  ~NotifySocket() {
    stop_ = true;
    reader_.join();
    ::close(fd_);
    fs::remove(path_);
  }
  struct Message {
    std::chrono::steady_clock::time_point at;
    std::string text;
  };
  std::vector<Message> messages() const {
    std::lock_guard lock(mutex_);
    return messages_;
  }
  // Every "KEY=value" line of every message with that key, in order.
  std::vector<std::string> values(const std::string& key) const {
    std::vector<std::string> out;
    for (const Message& m : messages()) {
      std::istringstream lines(m.text);
      for (std::string line; std::getline(lines, line);)
        if (line.rfind(key + "=", 0) == 0) out.push_back(line.substr(key.size() + 1));
    }
    return out;
  }

 private:
  fs::path path_;
  int fd_ = -1;
  std::atomic<bool> stop_{false};
  std::thread reader_;
  mutable std::mutex mutex_;
  std::vector<Message> messages_;
};

// The environment of the daemon the test starts (it inherits the test's), for one scope.
class ScopedEnv {
 public:
  ScopedEnv(const char* name, const std::string& value) : name_(name) {
    ::setenv(name, value.c_str(), 1);
  }
  ~ScopedEnv() { ::unsetenv(name_); }

 private:
  const char* name_;
};

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  for (std::string line; std::getline(in, line);) out.push_back(line);
  return out;
}

// The one line that starts with `prefix`; fails the test unless there is exactly one.
std::string only_line(const std::vector<std::string>& lines, const std::string& prefix) {
  std::vector<std::string> found;
  for (const auto& l : lines)
    if (l.rfind(prefix, 0) == 0) found.push_back(l);
  EXPECT_EQ(found.size(), 1u) << "lines starting with \"" << prefix << "\"";
  return found.empty() ? std::string() : found[0];
}

// quick-check with a prompt after the X sweep: the operator acknowledges it.
json quick_with_prompt() {
  json s = read_json(source_dir / "sequences" / "quick-check.json");
  s["steps"].insert(s["steps"].begin() + 3,
                    json{{"type", "prompt"}, {"message", "check the cable"}});
  return s;
}

TEST(DaemonOperations, EveryStageOfARunIsLoggedWithItsPriorityAndSystemdIsTold) {
  const fs::path socket_path =
      fs::temp_directory_path() / ("calbench-notify-" + std::to_string(::getpid()));
  NotifySocket notify(socket_path);
  ScopedEnv env("NOTIFY_SOCKET", socket_path.string());
  json config = read_json(source_dir / "config" / "sim-bench.json");
  for (auto& m : config["meters"]) m["timeout_s"] = 1;
  BenchProcesses bench("ops-log", 0.0, config);
  // One reading of the y meter is lost: the engine retries it (a warning).
  const json added = bench.control({{"op", "add_fault"},
                                    {"fault",
                                     {{"target", "dmm-y"},
                                      {"kind", "silence"},
                                      {"when", {{"after_requests", 28}}},
                                      {"count", 1}}}});
  ASSERT_TRUE(added.value("ok", false)) << added.dump();

  const auto api = bench.api();
  const auto submitted = api.post("/api/v1/runs", quick_with_prompt().dump());
  ASSERT_EQ(submitted.status, 201) << submitted.body;
  const std::string id = json::parse(submitted.body)["id"];
  // At the prompt: ask for a pause, then acknowledge; the run pauses before its next step.
  std::string final_state;
  api.follow_events([&](const std::string& type, const std::string& data) {
    const json e = json::parse(data);
    if (e.value("run", "") != id) return true;
    if (type == "prompt") {
      EXPECT_EQ(api.post("/api/v1/runs/" + id + "/pause", "").status, 202);
      EXPECT_EQ(api.post("/api/v1/runs/" + id + "/ack", "").status, 202);
    }
    if (type == "state" && e["state"] == "paused") {
      EXPECT_EQ(api.post("/api/v1/runs/" + id + "/resume", "").status, 202);
    }
    if (type == "state" && (e["state"] == "completed" || e["state"] == "failed")) {
      final_state = e["state"];
      return false;
    }
    return true;
  });
  ASSERT_EQ(final_state, "completed") << slurp(bench.dir() / "daemon.log");
  const std::string who = "run " + id;
  // The end line is the subscriber's last: wait for it rather than race it.
  ASSERT_TRUE([&] {
    for (int k = 0; k < 250; ++k) {
      if (slurp(bench.dir() / "daemon.log").find(who + " ended") != std::string::npos) return true;
      std::this_thread::sleep_for(20ms);
    }
    return false;
  }());
  const auto log = lines_of(slurp(bench.dir() / "daemon.log"));

  EXPECT_EQ(only_line(log, "<6>" + who + " submitted: "),
            "<6>" + who + " submitted: 18 positions, name quick-check");
  EXPECT_EQ(only_line(log, "<6>" + who + " started: "), "<6>" + who + " started: 18 positions");
  const std::string retry = only_line(log, "<4>" + who + " fault: dmm-y (");
  EXPECT_NE(retry.find(", attempt 1: "), std::string::npos) << retry;
  EXPECT_NE(retry.find("; retrying in 0.05 s"), std::string::npos) << retry;
  EXPECT_EQ(only_line(log, "<6>" + who + " waits for the operator"),
            "<6>" + who + " waits for the operator (step 3): check the cable");
  EXPECT_EQ(only_line(log, "<6>" + who + " acknowledged"),
            "<6>" + who + " acknowledged by the operator (step 3), going on");
  EXPECT_NE(only_line(log, "<6>" + who + " paused at ").find(" positions (step "),
            std::string::npos);
  EXPECT_EQ(only_line(log, "<6>" + who + " resumed ").rfind("<6>" + who + " resumed (step ", 0),
            0u);
  EXPECT_EQ(only_line(log, "<6>" + who + " ended "),
            "<6>" + who + " ended completed after 18/18 positions");
  // Nothing above info for a run that recovered, but the retry.
  for (const auto& l : log) EXPECT_NE(l.rfind("<3>", 0), 0u) << l;

  // Each sweep's constants, as the calibration has them (6 significant digits).
  const json calibration = read_json(bench.run_dir(id) / "calibration.json");
  const std::regex sweep_line(
      "<6>run \\S+ sweep complete \\(step (\\d+), axis ([XYZ]), (\\d+)/18 "
      "positions\\): paper additive (\\S+) V, multiplicative (\\S+) V/g");
  std::map<std::string, std::size_t> done_at;
  for (const auto& l : log) {
    std::smatch m;
    if (!std::regex_search(l, m, sweep_line)) continue;
    const json& paper = calibration["axes"][m[2].str()]["paper"];
    EXPECT_NEAR(std::stod(m[4]), paper["additive_v"].get<double>(),
                1e-5 * std::abs(paper["additive_v"].get<double>()))
        << l;
    EXPECT_NEAR(std::stod(m[5]), paper["multiplicative_v_per_g"].get<double>(),
                1e-5 * std::abs(paper["multiplicative_v_per_g"].get<double>()))
        << l;
    done_at[m[2]] = std::stoul(m[3]);
  }
  EXPECT_EQ(done_at, (std::map<std::string, std::size_t>{{"X", 6}, {"Y", 12}, {"Z", 18}}));

  // systemd heard that the daemon is ready and how the run went, and that it is idle again.
  EXPECT_EQ(notify.values("READY").size(), 1u);
  const auto status = notify.values("STATUS");
  ASSERT_FALSE(status.empty());
  bool measuring = false;
  for (const auto& s : status)
    if (s.rfind(who + ": measuring, ", 0) == 0 && s.find("/18 positions") != std::string::npos)
      measuring = true;
  EXPECT_TRUE(measuring) << "no STATUS=" << who << ": measuring, N/18 positions";
  const auto last_status = [&] { return notify.values("STATUS").back(); };
  for (int k = 0; k < 100 && last_status() != "idle"; ++k) std::this_thread::sleep_for(20ms);
  EXPECT_EQ(last_status(), "idle");
}

TEST(DaemonOperations, TheWatchdogIsToldWhileTheDaemonIsIdleAndWhileACampaignRuns) {
  const fs::path socket_path =
      fs::temp_directory_path() / ("calbench-watchdog-" + std::to_string(::getpid()));
  NotifySocket notify(socket_path);
  ScopedEnv env("NOTIFY_SOCKET", socket_path.string());
  ScopedEnv usec("WATCHDOG_USEC", "1000000");  // 1 s: WATCHDOG=1 every 0.5 s
  BenchProcesses bench("ops-watchdog", 0.0);
  std::this_thread::sleep_for(1600ms);
  const auto idle = notify.values("WATCHDOG").size();
  EXPECT_GE(idle, 2u) << "idle: WATCHDOG=1 every WatchdogSec/2";
  const std::string id = bench.submit(source_dir / "sequences" / "quick-check.json");
  ASSERT_EQ(bench.wait_for_end(id), "completed");
  std::this_thread::sleep_for(1100ms);
  EXPECT_GT(notify.values("WATCHDOG").size(), idle);
  for (const auto& v : notify.values("WATCHDOG")) EXPECT_EQ(v, "1");
  // Never two beats further apart than WatchdogSec: systemd would have killed the daemon.
  std::optional<std::chrono::steady_clock::time_point> previous;
  for (const auto& m : notify.messages()) {
    if (m.text.find("WATCHDOG=1") == std::string::npos) continue;
    if (previous) {
      EXPECT_LT(m.at - *previous, 1s);
    }
    previous = m.at;
  }
}

}  // namespace
}  // namespace calbench::testing
