// calbenchd for operators and systemd: the runs' lifecycle in the log, STATUS=
// and WATCHDOG=1 through a NOTIFY_SOCKET the test binds (an engine that hangs stops it), the
// automatic resume of a run the daemon died under, the run queue over HTTP.
#include <gtest/gtest.h>
#include <poll.h>
#include <signal.h>
#include <stdlib.h>
#include <sys/resource.h>
#include <sys/socket.h>
#include <sys/un.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <atomic>
#include <cmath>
#include <functional>
#include <map>
#include <mutex>
#include <optional>
#include <regex>
#include <sstream>
#include <thread>

#include "bench_processes.hpp"
#include "daemon_under_test.hpp"
#include "test_time.hpp"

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

// The simulated bench at time scale 0 with 1 s meter timeouts (a silenced meter fails fast),
// and a calbenchd that tells systemd through a NOTIFY_SOCKET the test binds.
struct NotifiedBench {
  explicit NotifiedBench(const std::string& name)
      : socket_path(fs::temp_directory_path() /
                    ("calbench-notify-" + name + "-" + std::to_string(::getpid()))),
        notify(socket_path),
        env("NOTIFY_SOCKET", socket_path.string()),
        bench(name, 0.0, short_meter_timeouts()) {}
  static json short_meter_timeouts() {
    json config = read_json(source_dir / "config" / "sim-bench.json");
    for (auto& m : config["meters"]) m["timeout_s"] = 1;
    return config;
  }
  fs::path socket_path;
  NotifySocket notify;
  ScopedEnv env;
  BenchProcesses bench;
};

TEST(DaemonOperations, EveryStageOfARunIsLoggedWithItsPriorityAndSystemdIsTold) {
  NotifiedBench notified("ops-log");
  NotifySocket& notify = notified.notify;
  BenchProcesses& bench = notified.bench;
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

// The step numbers of STATUS=run ID: ..., step N, ... in the order systemd got them.
std::vector<int> status_steps(const std::vector<std::string>& status, const std::string& who) {
  std::vector<int> steps;
  const std::regex step(", step (\\d+)");
  for (const auto& s : status) {
    std::smatch m;
    if (s.rfind(who + ": ", 0) == 0 && std::regex_search(s, m, step))
      steps.push_back(std::stoi(m[1]));
  }
  return steps;
}

TEST(DaemonOperations, StatusKeepsTheLastFailureUntilTheNextRunAndNeverStepsBack) {
  NotifiedBench notified("ops-status");
  NotifySocket& notify = notified.notify;
  BenchProcesses& bench = notified.bench;
  const auto last_status = [&] {
    const auto values = notify.values("STATUS");
    return values.empty() ? std::string() : values.back();
  };
  const auto wait_status = [&](const std::function<bool(const std::string&)>& done) {
    for (int k = 0; k < 250 && !done(last_status()); ++k) std::this_thread::sleep_for(20ms);
    return last_status();
  };

  // The z meter goes silent for good after a few positions: the run fails.
  ASSERT_TRUE(bench
                  .control({{"op", "add_fault"},
                            {"fault",
                             {{"target", "dmm-z"},
                              {"kind", "silence"},
                              {"when", {{"after_requests", 33}}},
                              {"count", 0}}}})
                  .value("ok", false));
  const fs::path quick = source_dir / "sequences" / "quick-check.json";
  const std::string failed = bench.submit(quick);
  ASSERT_EQ(bench.wait_for_end(failed), "failed");
  const std::string idle =
      wait_status([](const std::string& s) { return s.rfind("idle", 0) == 0; });
  EXPECT_EQ(idle.rfind("idle; run " + failed + " failed: dmm-z", 0), 0u) << idle;

  // The next run clears it once it starts; it ends idle, without the old failure.
  ASSERT_TRUE(bench.control({{"op", "clear_faults"}}).value("ok", false));
  const std::string next = bench.submit(quick);
  ASSERT_EQ(bench.wait_for_end(next), "completed");
  EXPECT_EQ(wait_status([](const std::string& s) { return s == "idle"; }), "idle");
  const auto status = notify.values("STATUS");
  const auto started = std::find_if(status.begin(), status.end(), [&](const std::string& s) {
    return s.rfind("run " + next + ": ", 0) == 0;
  });
  ASSERT_NE(started, status.end());
  for (auto it = started; it != status.end(); ++it)
    EXPECT_EQ(it->find("failed"), std::string::npos) << *it;
  // quick-check's steps 0..6 (home, move, sweep, move, sweep, sweep, park), never back.
  const std::vector<int> steps = status_steps(status, "run " + next);
  ASSERT_FALSE(steps.empty());
  EXPECT_TRUE(std::is_sorted(steps.begin(), steps.end())) << ::testing::PrintToString(steps);
  EXPECT_EQ(steps.back(), 6) << ::testing::PrintToString(steps);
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

// The times between consecutive WATCHDOG=1 messages, each with the time it ended at.
std::vector<std::pair<std::chrono::steady_clock::time_point, std::chrono::duration<double>>>
watchdog_gaps(const NotifySocket& notify) {
  std::vector<std::pair<std::chrono::steady_clock::time_point, std::chrono::duration<double>>> out;
  std::optional<std::chrono::steady_clock::time_point> previous;
  for (const auto& m : notify.messages()) {
    if (m.text.find("WATCHDOG=1") == std::string::npos) continue;
    if (previous) out.push_back({m.at, m.at - *previous});
    previous = m.at;
  }
  return out;
}

std::size_t count_of_lines(const std::vector<std::string>& lines, const std::string& prefix) {
  return std::size_t(std::count_if(lines.begin(), lines.end(),
                                   [&](const std::string& l) { return l.rfind(prefix, 0) == 0; }));
}

TEST(DaemonOperations, TheWatchdogStopsWhileTheEngineHangsInOneCallAndComesBackAfter) {
  const fs::path socket_path =
      fs::temp_directory_path() / ("calbench-hang-" + std::to_string(::getpid()));
  NotifySocket notify(socket_path);
  ScopedEnv env("NOTIFY_SOCKET", socket_path.string());
  ScopedEnv usec("WATCHDOG_USEC", "1000000");  // WatchdogSec 1 s: checked every 0.5 s
  // The sweep stage's reply comes 2.5 s late, within its 5 s response time-out: the engine
  // hangs in that one Modbus exchange (no fault, no retry), longer than WatchdogSec.
  json config = read_json(source_dir / "config" / "sim-bench.json");
  config["stages"][0]["response_timeout_s"] = 5;
  BenchProcesses bench("ops-hang", 0.0, config);
  const auto api = bench.api();
  const auto submitted = api.post("/api/v1/runs", quick_with_prompt().dump());
  ASSERT_EQ(submitted.status, 201) << submitted.body;
  const std::string id = json::parse(submitted.body)["id"];
  std::optional<std::chrono::steady_clock::time_point> acknowledged;
  std::string final_state;
  api.follow_events([&](const std::string& type, const std::string& data) {
    const json e = json::parse(data);
    if (e.value("run", "") != id) return true;
    if (type == "prompt") {
      // The engine waits here (and beats); its next move is the Y sweep's first.
      const json added = bench.control(
          {{"op", "add_fault"},
           {"fault", {{"target", "sweep"}, {"kind", "delay"}, {"delay_s", 2.5}, {"count", 1}}}});
      EXPECT_TRUE(added.value("ok", false)) << added.dump();
      acknowledged = std::chrono::steady_clock::now();
      EXPECT_EQ(api.post("/api/v1/runs/" + id + "/ack", "").status, 202);
    }
    if (type == "state" && (e["state"] == "completed" || e["state"] == "failed")) {
      final_state = e["state"];
      return false;
    }
    return true;
  });
  ASSERT_EQ(final_state, "completed") << slurp(bench.dir() / "daemon.log");
  ASSERT_TRUE(acknowledged);
  const json faults = bench.control({{"op", "list_faults"}});
  ASSERT_EQ(faults["faults"].size(), 1u) << faults.dump();
  EXPECT_EQ(faults["faults"][0]["fired"], 1) << faults.dump();
  // Beats after the hang: the idle manager's, then (bounded wait) at least two.
  const auto gaps_now = [&] { return watchdog_gaps(notify); };
  for (int k = 0; k < 100; ++k) {
    const auto g = gaps_now();
    if (!g.empty() && g.back().first > *acknowledged + 4s) break;
    std::this_thread::sleep_for(20ms);
  }
  const auto gaps = gaps_now();
  ASSERT_FALSE(gaps.empty());
  // Before the acknowledgement (idle, homing, the X sweep, the prompt) never a gap of
  // WatchdogSec; after it exactly one: the 2.5 s reply less the 1 s the watchdog allows.
  std::vector<double> long_gaps_s;
  for (const auto& [end, gap] : gaps) {
    if (end < *acknowledged) {
      EXPECT_LT(gap.count(), 1.0);
    }
    if (gap.count() >= 1.0) long_gaps_s.push_back(gap.count());
  }
  ASSERT_EQ(long_gaps_s.size(), 1u) << "WATCHDOG=1 stops once, while the engine hangs";
  std::printf("WATCHDOG=1 silent for %.2f s while the engine hung 2.5 s (WatchdogSec 1 s)\n",
              long_gaps_s[0]);
  EXPECT_GT(long_gaps_s[0], 1.4);
  EXPECT_LT(long_gaps_s[0], 2.5 + 1.5);
  std::size_t after = 0;
  bool past = false;
  for (const auto& [end, gap] : gaps) {
    if (past) ++after;
    if (gap.count() >= 1.0) past = true;
  }
  EXPECT_GE(after, 2u) << "WATCHDOG=1 comes back after the hang";
  // The log says when the beats stopped and when they came back, once each, in that order.
  const auto log = lines_of(slurp(bench.dir() / "daemon.log"));
  EXPECT_EQ(count_of_lines(log, "<3>the engine has shown no heartbeat for 1 s"), 1u);
  EXPECT_EQ(count_of_lines(log, "<4>the engine beats again"), 1u);
  const auto stopped_at = std::find_if(log.begin(), log.end(), [](const std::string& l) {
    return l.rfind("<3>the engine has shown no heartbeat", 0) == 0;
  });
  const auto back_at = std::find_if(log.begin(), log.end(), [](const std::string& l) {
    return l.rfind("<4>the engine beats again", 0) == 0;
  });
  EXPECT_LT(stopped_at, back_at);
  // A hang, not a fault: the run measured every position and journaled no fault.
  std::map<std::string, int> types;
  for (const std::string& line : lines_of(slurp(bench.run_dir(id) / "journal.jsonl")))
    ++types[json::parse(line).value("type", "")];
  EXPECT_EQ(types["reading"], 18);
  EXPECT_EQ(types.count("stage_fault"), 0u);
  EXPECT_EQ(types.count("fault"), 0u);
}

// The run's status by GET until `done(status)` or 30 s.
json status_until(const cli::ApiClient& api, const std::string& id,
                  const std::function<bool(const json&)>& done) {
  json status;
  for (int k = 0; k < 600; ++k) {
    const auto r = api.get("/api/v1/runs/" + id);
    status = r.status == 200 ? json::parse(r.body) : json{{"http", r.status}};
    if (done(status)) break;
    std::this_thread::sleep_for(50ms);
  }
  return status;
}

// The journal's records by type, and how many times each position was read.
struct JournalCounts {
  std::map<std::string, int> types;
  std::map<std::size_t, int> readings;
};
JournalCounts journal_counts(const fs::path& run_dir) {
  JournalCounts c;
  for (const std::string& line : lines_of(slurp(run_dir / "journal.jsonl"))) {
    if (line.empty()) continue;
    const json r = json::parse(line);
    ++c.types[r.value("type", "")];
    if (r.value("type", "") == "reading") ++c.readings[r["position"].get<std::size_t>()];
  }
  return c;
}

// quick-check with the prompt after the X sweep, run until the engine waits at it.
std::string run_to_the_prompt(const BenchProcesses& bench) {
  const auto api = bench.api();
  const auto submitted = api.post("/api/v1/runs", quick_with_prompt().dump());
  EXPECT_EQ(submitted.status, 201) << submitted.body;
  const std::string id = json::parse(submitted.body).value("id", "");
  api.follow_events([&](const std::string& type, const std::string& data) {
    return !(type == "prompt" && json::parse(data).value("run", "") == id);
  });
  return id;
}

TEST(DaemonOperations, ARunTheDaemonDiedUnderResumesByItselfAndMeasuresEachPositionOnce) {
  BenchProcesses bench("ops-autoresume", 0.0);
  const std::string id = run_to_the_prompt(bench);
  // Acknowledged, the run goes on with the Y sweep; the x meter's next reply is held back 3 s,
  // so that SIGKILL lands while position 6 is being measured.
  const json added = bench.control(
      {{"op", "add_fault"},
       {"fault", {{"target", "dmm-x"}, {"kind", "delay"}, {"delay_s", 3.0}, {"count", 1}}}});
  ASSERT_TRUE(added.value("ok", false)) << added.dump();
  ASSERT_EQ(bench.api().post("/api/v1/runs/" + id + "/ack", "").status, 202);
  bool fired = false;
  for (int k = 0; k < 250 && !fired; ++k) {
    fired = bench.control({{"op", "list_faults"}})["faults"][0].value("fired", 0) == 1;
    if (!fired) std::this_thread::sleep_for(20ms);
  }
  ASSERT_TRUE(fired) << "the engine never asked the x meter again";
  bench.kill_daemon();
  {
    const JournalCounts c = journal_counts(bench.run_dir(id));
    EXPECT_EQ(c.readings.size(), 6u) << "the X sweep, and position 6 lost with the daemon";
    EXPECT_EQ(c.types.count("shutdown"), 0u);
    EXPECT_EQ(c.types.count("end"), 0u);
  }
  EXPECT_TRUE(fs::exists(bench.data_dir() / "current-run"));

  bench.start_daemon();
  const auto api = bench.api();
  const json status = status_until(api, id, [](const json& s) {
    const std::string state = s.value("state", "");
    return state == "completed" || state == "failed" || state == "aborted" ||
           state == "interrupted";
  });
  ASSERT_EQ(status.value("state", ""), "completed")
      << status.dump() << slurp(bench.dir() / "daemon.log");
  EXPECT_EQ(status["progress"]["done"], 18);
  EXPECT_EQ(status["auto_resumes"], 1);
  JournalCounts c = journal_counts(bench.run_dir(id));
  ASSERT_EQ(c.readings.size(), 18u);
  for (const auto& [position, n] : c.readings) EXPECT_EQ(n, 1) << "position " << position;
  EXPECT_EQ(c.types["start"], 1);
  EXPECT_EQ(c.types["resumed"], 1);
  EXPECT_EQ(c.types["end"], 1);
  EXPECT_EQ(c.types["prompt"], 1) << "the acknowledged prompt is not asked again";
  EXPECT_EQ(c.types.count("shutdown"), 0u);
  ASSERT_TRUE(wait_for_text(bench.dir() / "daemon.log", "run " + id + " ended completed", 5s));
  const auto log = lines_of(slurp(bench.dir() / "daemon.log"));
  EXPECT_EQ(only_line(log, "<4>run " + id + " resuming automatically"),
            "<4>run " + id +
                " resuming automatically at 6/18 positions (attempt 1 of 3): calbenchd ended "
                "without stopping it");
  // The run leaves the bench (and DATA/current-run goes) once its thread has parked and closed
  // the instruments, which may come after the end's log line.
  const auto deadline = std::chrono::steady_clock::now() + test_support::within(10s);
  while (fs::exists(bench.data_dir() / "current-run") &&
         std::chrono::steady_clock::now() < deadline)
    std::this_thread::sleep_for(20ms);
  EXPECT_FALSE(fs::exists(bench.data_dir() / "current-run"));
}

TEST(DaemonOperations, ARunStoppedBySigtermOrWithAutoResumeOffStaysInterrupted) {
  BenchProcesses bench("ops-noresume", 0.0);
  const std::string stopped = run_to_the_prompt(bench);
  const int status = bench.stop_daemon();  // SIGTERM while the run waits for the operator
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
  EXPECT_EQ(journal_counts(bench.run_dir(stopped)).types["shutdown"], 1);
  EXPECT_FALSE(fs::exists(bench.data_dir() / "current-run"));
  // The decision is taken before the daemon is ready: what it answers first is final.
  bench.start_daemon();
  auto api = bench.api();
  EXPECT_EQ(json::parse(api.get("/api/v1/runs/" + stopped).body)["state"], "interrupted");
  EXPECT_TRUE(json::parse(api.get("/api/v1/bench").body)["campaign"].is_null());
  EXPECT_EQ(journal_counts(bench.run_dir(stopped)).types.count("resumed"), 0u);

  // A crash, with --no-auto-resume: the run stays as the crash left it, and the log says why.
  const auto aborted = api.post("/api/v1/runs/" + stopped + "/abort", "");
  EXPECT_EQ(aborted.status, 409) << "not running: " << aborted.body;
  const std::string crashed = run_to_the_prompt(bench);
  bench.kill_daemon();
  bench.start_daemon({"--no-auto-resume"});
  api = bench.api();
  EXPECT_EQ(json::parse(api.get("/api/v1/runs/" + crashed).body)["state"], "interrupted");
  EXPECT_TRUE(json::parse(api.get("/api/v1/bench").body)["campaign"].is_null());
  const auto log = lines_of(slurp(bench.dir() / "daemon.log"));
  EXPECT_EQ(count_of_lines(log, "<4>run " + stopped + " resuming automatically"), 0u);
  EXPECT_EQ(count_of_lines(log, "<4>run " + crashed + " resuming automatically"), 0u);
  EXPECT_EQ(only_line(log, "<4>run " + crashed + " held the bench"),
            "<4>run " + crashed +
                " held the bench when calbenchd ended; not resumed automatically: automatic "
                "resume is off (calbenchd --no-auto-resume); `calbench resume " +
                crashed + "` continues it where it can be");
  EXPECT_FALSE(fs::exists(bench.data_dir() / "current-run"));
}

// systemd's part played by the test: WatchdogSec 1 s; when WATCHDOG=1 has not come for that
// long while the engine hangs, SIGABRT (what systemd sends), and a new calbenchd on the same
// data directory, as Restart=on-failure starts it. The run resumes by itself and completes.
TEST(DaemonOperations, AHungEngineKilledByTheWatchdogIsRestartedAndItsRunResumes) {
  const rlimit no_core{0, 0};
  ::setrlimit(RLIMIT_CORE, &no_core);  // SIGABRT: no core file from the daemon
  const fs::path socket_path =
      fs::temp_directory_path() / ("calbench-abrt-" + std::to_string(::getpid()));
  NotifySocket notify(socket_path);
  ScopedEnv env("NOTIFY_SOCKET", socket_path.string());
  ScopedEnv usec("WATCHDOG_USEC", "1000000");
  json config = read_json(source_dir / "config" / "sim-bench.json");
  config["stages"][0]["response_timeout_s"] = 30;  // the hang outlasts the watchdog
  BenchProcesses bench("ops-abrt", 0.0, config);
  const std::string id = run_to_the_prompt(bench);
  const json added = bench.control(
      {{"op", "add_fault"},
       {"fault", {{"target", "sweep"}, {"kind", "delay"}, {"delay_s", 20.0}, {"count", 1}}}});
  ASSERT_TRUE(added.value("ok", false)) << added.dump();
  ASSERT_EQ(bench.api().post("/api/v1/runs/" + id + "/ack", "").status, 202);
  // Watch as systemd does: the time since the last WATCHDOG=1 (bounded: 15 s).
  const auto last_beat = [&] {
    std::optional<std::chrono::steady_clock::time_point> last;
    for (const auto& m : notify.messages())
      if (m.text.find("WATCHDOG=1") != std::string::npos) last = m.at;
    return last;
  };
  bool overdue = false;
  for (int k = 0; k < 750 && !overdue; ++k) {
    const auto last = last_beat();
    overdue = last && std::chrono::steady_clock::now() - *last > 1s;
    if (!overdue) std::this_thread::sleep_for(20ms);
  }
  ASSERT_TRUE(overdue) << "WATCHDOG=1 never stopped";
  EXPECT_EQ(bench.control({{"op", "list_faults"}})["faults"][0]["fired"], 1);
  ::kill(bench.daemon_pid(), SIGABRT);
  const int status = bench.stop_daemon();
  EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGABRT) << status;

  bench.start_daemon();
  const json end = status_until(bench.api(), id, [](const json& s) {
    const std::string state = s.value("state", "");
    return state == "completed" || state == "failed" || state == "aborted" ||
           state == "interrupted";
  });
  ASSERT_EQ(end.value("state", ""), "completed") << end.dump() << slurp(bench.dir() / "daemon.log");
  EXPECT_EQ(end["auto_resumes"], 1);
  const JournalCounts c = journal_counts(bench.run_dir(id));
  ASSERT_EQ(c.readings.size(), 18u);
  for (const auto& [position, n] : c.readings) EXPECT_EQ(n, 1) << "position " << position;
  EXPECT_EQ(c.types.at("resumed"), 1);
  EXPECT_EQ(c.types.count("shutdown"), 0u);
  // The new daemon beats again: READY=1 twice (one per daemon), WATCHDOG=1 after the second.
  EXPECT_EQ(notify.values("READY").size(), 2u);
  std::optional<std::chrono::steady_clock::time_point> second_ready;
  for (const auto& m : notify.messages())
    if (m.text.find("READY=1") != std::string::npos) second_ready = m.at;
  ASSERT_TRUE(second_ready);
  for (int k = 0; k < 100 && !(last_beat() > second_ready); ++k) std::this_thread::sleep_for(20ms);
  EXPECT_GT(last_beat(), second_ready) << "no WATCHDOG=1 from the restarted daemon within 2 s";
}

}  // namespace
}  // namespace calbench::testing
