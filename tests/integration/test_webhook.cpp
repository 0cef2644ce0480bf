// The bench config's webhook against receivers on loopback: one that answers gets the prompt and
// the end of a run; one that accepts and never answers neither slows nor stops the run, and the
// daemon logs that it gave up after its retries; a bad webhook URL is refused at start.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <condition_variable>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <mutex>
#include <thread>

#include "bench_processes.hpp"
#include "loopback_listener.hpp"
#include "test_time.hpp"

namespace calbench::testing {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;

struct ReceivedRequest {
  std::string head;  // request line and headers
  json body;
};

// An HTTP receiver on 127.0.0.1, an ephemeral port, on a thread of its own: it answers every
// request 204 and keeps it, or (silent) accepts every connection and never reads or answers.
class Receiver {
 public:
  explicit Receiver(bool silent) : silent_(silent) {
    thread_ = std::thread([this] { serve(); });
  }
  ~Receiver() {
    listener_.shut_down();  // ends the accept
    thread_.join();
    for (const int fd : held_) ::close(fd);
  }
  int port() const { return listener_.port(); }
  std::size_t connections() const {
    std::lock_guard lock(mutex_);
    return connections_;
  }
  // The requests once `enough` holds of them, or what came by the deadline.
  std::vector<ReceivedRequest> wait_for(
      const std::function<bool(const std::vector<ReceivedRequest>&)>& enough,
      std::chrono::seconds timeout = 30s) const {
    std::unique_lock lock(mutex_);
    received_.wait_for(lock, timeout, [&] { return enough(requests_); });
    return requests_;
  }

 private:
  void serve() {
    for (;;) {
      const int fd = listener_.accept();
      if (fd < 0) return;
      {
        std::lock_guard lock(mutex_);
        ++connections_;
      }
      if (silent_) {
        held_.push_back(fd);
        continue;
      }
      answer(fd);
      ::close(fd);
    }
  }
  void answer(int fd) {
    std::string text;
    char buffer[4096];
    std::size_t head_end = std::string::npos, length = 0;
    while (head_end == std::string::npos || text.size() < head_end + 4 + length) {
      const ssize_t n = ::read(fd, buffer, sizeof buffer);
      if (n <= 0) return;
      text.append(buffer, std::size_t(n));
      if (head_end == std::string::npos &&
          (head_end = text.find("\r\n\r\n")) != std::string::npos) {
        const auto at = text.find("Content-Length: ");
        if (at != std::string::npos && at < head_end) length = std::stoul(text.substr(at + 16));
      }
    }
    const std::string reply = "HTTP/1.1 204 No Content\r\nConnection: close\r\n\r\n";
    if (::write(fd, reply.data(), reply.size()) < 0) return;
    {
      std::lock_guard lock(mutex_);
      requests_.push_back({text.substr(0, head_end), json::parse(text.substr(head_end + 4))});
    }
    received_.notify_all();
  }

  const bool silent_;
  LoopbackListener listener_;
  mutable std::mutex mutex_;
  mutable std::condition_variable received_;
  std::vector<ReceivedRequest> requests_;
  std::size_t connections_ = 0;
  std::vector<int> held_;  // the silent receiver's connections, open until it goes
  std::thread thread_;
};

json bench_with_notify(const json& notify) {
  json bench = read_json(source_dir / "config" / "sim-bench.json");
  bench["notify"] = notify;
  return bench;
}

fs::path prompt_sequence(const BenchProcesses& bench) {
  const fs::path sequence = bench.dir() / "prompt.json";
  std::ofstream(sequence) << R"({"schema": "calbench.sequence/1", "name": "prompt-dwell",
    "meter": {"nplc": 1, "samples_per_position": 3},
    "steps": [{"type": "home"}, {"type": "prompt", "message": "Check the sensor cable"},
              {"type": "dwell", "readings": 50, "label": "Z up"}, {"type": "park"}]})";
  return sequence;
}

void wait_for_state(const BenchProcesses& bench, const std::string& id, const std::string& state) {
  bench.api().follow_events([&](const std::string& type, const std::string& data) {
    const json e = json::parse(data);
    return !(type == "state" && e.value("run", "") == id && e.value("state", "") == state);
  });
}

// The daemon's log once it holds `text` (it is written after the fact it tells), or by the
// deadline.
std::string log_holding(const BenchProcesses& bench, const std::string& text,
                        std::chrono::seconds timeout = 30s) {
  const auto deadline = std::chrono::steady_clock::now() + test_support::within(timeout);
  std::string log = slurp(bench.dir() / "daemon.log");
  while (log.find(text) == std::string::npos && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(50ms);
    log = slurp(bench.dir() / "daemon.log");
  }
  return log;
}

const auto has_event = [](const std::string& event) {
  return [event](const std::vector<ReceivedRequest>& requests) {
    for (const ReceivedRequest& r : requests)
      if (r.body.value("event", "") == event) return true;
    return false;
  };
};

TEST(Webhook, TheReceiverGetsThePromptAndTheEndAndNoSecretIsLogged) {
  const Receiver receiver(false);
  const std::string webhook =
      "http://127.0.0.1:" + std::to_string(receiver.port()) + "/hook?key=query-secret";
  BenchProcesses bench("webhook", 0.0,
                       bench_with_notify({{"webhook", webhook},
                                          {"token", "token-secret"},
                                          {"timeout_s", 5},
                                          {"retries", 2},
                                          {"backoff_s", 0.1}}));
  const std::string id = bench.submit(prompt_sequence(bench));
  const auto prompted = receiver.wait_for(has_event("prompt"));
  ASSERT_TRUE(has_event("prompt")(prompted)) << slurp(bench.dir() / "daemon.log");
  const ReceivedRequest& prompt = prompted.front();
  EXPECT_EQ(prompt.head.substr(0, prompt.head.find("\r\n")),
            "POST /hook?key=query-secret HTTP/1.1");
  EXPECT_NE(prompt.head.find("Authorization: Bearer token-secret"), std::string::npos);
  EXPECT_NE(prompt.head.find("Content-Type: application/json"), std::string::npos);
  EXPECT_EQ(prompt.body["run"], id);
  EXPECT_EQ(prompt.body["event"], "prompt");
  EXPECT_EQ(prompt.body["state"], "waiting-for-operator");
  EXPECT_EQ(prompt.body["message"], "Check the sensor cable");
  EXPECT_EQ(prompt.body["step"], 1);
  EXPECT_TRUE(prompt.body["time"].is_string());

  wait_for_state(bench, id, "waiting-for-operator");
  ASSERT_EQ(bench.api().post("/api/v1/runs/" + id + "/ack", "").status, 202);
  ASSERT_EQ(bench.wait_for_end(id), "completed");
  const auto all = receiver.wait_for(has_event("ended"));
  ASSERT_EQ(all.size(), 2u) << "the prompt and the end, nothing else";
  EXPECT_EQ(all[1].body["event"], "ended");
  EXPECT_EQ(all[1].body["run"], id);
  EXPECT_EQ(all[1].body["state"], "completed");
  EXPECT_FALSE(all[1].body.contains("error"));

  const std::string shown = "webhook http://127.0.0.1:" + std::to_string(receiver.port()) + "/hook";
  const std::string log =
      log_holding(bench, shown + ": the ended notification of run " + id + " delivered (HTTP 204)");
  EXPECT_NE(log.find(shown + ": the prompt notification of run " + id + " delivered (HTTP 204)"),
            std::string::npos)
      << log;
  EXPECT_NE(log.find(shown + ": the ended notification of run " + id + " delivered"),
            std::string::npos)
      << log;
  EXPECT_EQ(log.find("query-secret"), std::string::npos) << log;
  EXPECT_EQ(log.find("token-secret"), std::string::npos) << log;
  // run.json keeps the bench config with its token redacted.
  EXPECT_EQ(slurp(bench.run_dir(id) / "run.json").find("token-secret"), std::string::npos);
}

TEST(Webhook, AFaultTheEngineGivesUpOnAndTheFailedEndReachTheReceiver) {
  const Receiver receiver(false);
  json config = bench_with_notify(
      {{"webhook", "http://127.0.0.1:" + std::to_string(receiver.port()) + "/faults"}});
  for (auto& m : config["meters"]) m["timeout_s"] = 1;
  BenchProcesses bench("webhook-fault", 0.0, config);
  // The z meter goes silent for good once the set-up and a few positions are in.
  const json added = bench.control({{"op", "add_fault"},
                                    {"fault",
                                     {{"target", "dmm-z"},
                                      {"kind", "silence"},
                                      {"when", {{"after_requests", 33}}},
                                      {"count", 0}}}});
  ASSERT_TRUE(added.value("ok", false)) << added.dump();
  const std::string id = bench.submit(source_dir / "sequences" / "quick-check.json");
  ASSERT_EQ(bench.wait_for_end(id), "failed") << slurp(bench.dir() / "daemon.log");
  const auto all = receiver.wait_for(has_event("ended"));
  ASSERT_GE(all.size(), 2u) << "the fault given up on, then the end";
  EXPECT_EQ(all[0].body["event"], "gave_up");
  EXPECT_EQ(all[0].body["run"], id);
  EXPECT_EQ(all[0].body["instrument"], "dmm-z");
  EXPECT_NE(all[0].body["error"].get<std::string>().find("dmm-z"), std::string::npos);
  const json& ended = all.back().body;
  EXPECT_EQ(ended["event"], "ended");
  EXPECT_EQ(ended["state"], "failed");
  EXPECT_NE(ended["error"].get<std::string>().find("dmm-z"), std::string::npos);
}

TEST(Webhook, AReceiverThatNeverAnswersNeitherSlowsNorStopsTheRun) {
  const Receiver receiver(true);
  const std::string webhook = "http://127.0.0.1:" + std::to_string(receiver.port()) + "/silent";
  // The prompt's notification is given up on no sooner than 3 + 1 + 3 s after the prompt: the
  // run, acknowledged at once and seconds long at time scale 0, ends before that.
  BenchProcesses bench(
      "webhook-silent", 0.0,
      bench_with_notify(
          {{"webhook", webhook}, {"timeout_s", 3}, {"retries", 1}, {"backoff_s", 1}}));
  const std::string id = bench.submit(prompt_sequence(bench));
  wait_for_state(bench, id, "waiting-for-operator");
  ASSERT_EQ(bench.api().post("/api/v1/runs/" + id + "/ack", "").status, 202);
  ASSERT_EQ(bench.wait_for_end(id), "completed");
  const std::string shown =
      "webhook http://127.0.0.1:" + std::to_string(receiver.port()) + "/silent";
  const std::string gave_up_prompt =
      shown + " gave up on the prompt notification of run " + id + " after 2 attempts: no answer";
  const std::string gave_up_end =
      shown + " gave up on the ended notification of run " + id + " after 2 attempts: no answer";
  const std::string log = log_holding(bench, gave_up_end, 60s);
  const auto ended_line = log.find("run " + id + " ended completed");
  const auto prompt_line = log.find(gave_up_prompt);
  ASSERT_NE(ended_line, std::string::npos) << log;
  ASSERT_NE(prompt_line, std::string::npos) << log;
  EXPECT_NE(log.find(gave_up_end), std::string::npos) << log;
  EXPECT_LT(ended_line, prompt_line) << "the run ended while the prompt's delivery was retried";
  EXPECT_EQ(receiver.connections(), 4u) << "two attempts for each of the two notifications";
  // The daemon stops at once, a receiver that never answers notwithstanding.
  const auto t0 = std::chrono::steady_clock::now();
  const int status = bench.stop_daemon();
  EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0) << status;
  EXPECT_LT(std::chrono::steady_clock::now() - t0, 10s);
}

TEST(Webhook, ABadWebhookIsRefusedAtStartNamingTheFileThePointerAndWhy) {
  const fs::path dir =
      fs::temp_directory_path() / ("calbench-it-webhook-bad-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const std::vector<std::pair<json, std::string>> cases{
      {{{"webhook", "https://127.0.0.1:9/hook"}}, "/notify/webhook: https:// is not supported"},
      {{{"webhook", "http://ops:pa55word@127.0.0.1:9/hook"}},
       "/notify/webhook: must not hold a user name or password"},
      {{{"webhook", "ftp://127.0.0.1/hook"}}, "/notify/webhook: the scheme must be http://"},
      {{{"webhook", "http://127.0.0.1:99999/hook"}}, "/notify/webhook: the port 99999"},
      {{{"webhook", "http://:8080/hook"}}, "/notify/webhook: has no host"},
      {{{"webhook", "http://127.0.0.1/a b"}}, "/notify/webhook: must not hold spaces"},
      {{{"webhook", "http://127.0.0.1/hook"}, {"retries", -1}}, "/notify/retries: "},
      {{{"webhook", "http://127.0.0.1/hook"}, {"timeout_s", 0}}, "/notify/timeout_s: "},
      {{{"timeout_s", 1}}, "/notify/webhook: missing required field"},
  };
  for (const auto& [notify, expected] : cases) {
    json bench = bench_with_notify(notify);
    bench.erase("simulation");
    const fs::path config = dir / "bench.json";
    std::ofstream(config) << bench.dump(2);
    const fs::path out = dir / "output.txt";
    const int status = std::system(("timeout -s KILL 10 " + (bin_dir / "calbenchd").string() +
                                    " --config " + config.string() + " --data-dir " +
                                    (dir / "data").string() + " >" + out.string() + " 2>&1")
                                       .c_str());
    const std::string output = slurp(out);
    EXPECT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 2) << notify << ": " << output;
    EXPECT_NE(output.find(config.string() + ": " + expected), std::string::npos)
        << notify << ": " << output;
    EXPECT_EQ(output.find("pa55word"), std::string::npos) << output;
  }
  fs::remove_all(dir);
}

}  // namespace
}  // namespace calbench::testing
