// The HTTP API against clients that misbehave on purpose: quiet connections, slow
// bodies, too many event streams, absurd paths; none may lock the API out or kill the daemon.
#include <gtest/gtest.h>

#include <thread>

#include "bench_processes.hpp"
#include "daemon_under_test.hpp"
#include "test_time.hpp"

namespace calbench::testing {
namespace {

using nlohmann::json;
using namespace std::chrono_literals;

const fs::path quick_sequence = source_dir / "sequences" / "quick-check.json";

std::string get_request(const std::string& target, const std::string& token,
                        const std::string& extra = "") {
  return "GET " + target + " HTTP/1.1\r\nHost: 127.0.0.1\r\n" +
         (token.empty() ? "" : "Authorization: Bearer " + token + "\r\n") + extra + "\r\n";
}

int status_of(const std::string& response) {
  if (response.rfind("HTTP/1.1 ", 0) != 0) return -1;
  return std::stoi(response.substr(9, 3));
}

double seconds_since(std::chrono::steady_clock::time_point t) {
  return std::chrono::duration<double>(std::chrono::steady_clock::now() - t).count();
}

TEST(HostileClients, FortyQuietConnectionsAndASlowBodyDoNotLockOutTheApi) {
  DaemonUnderTest bench("quiet", 0.0);
  bench.start();
  std::vector<std::unique_ptr<RawClient>> quiet;
  for (int i = 0; i < 40; ++i) quiet.push_back(std::make_unique<RawClient>(bench.port()));
  RawClient slow(bench.port());
  slow.send("POST /api/v1/runs HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer " +
            bench.token() + "\r\nContent-Type: application/json\r\nContent-Length: 100\r\n\r\n{");
  std::this_thread::sleep_for(200ms);  // every one of them accepted before the real client

  const auto asked = std::chrono::steady_clock::now();
  const auto runs = bench.api().get("/api/v1/runs");
  const double took_s = seconds_since(asked);
  EXPECT_EQ(runs.status, 200) << runs.body;
  EXPECT_TRUE(json::parse(runs.body).contains("runs")) << runs.body;
  EXPECT_LT(took_s, 1.0) << "an authenticated GET behind 41 idle connections";
  std::printf("GET /api/v1/runs behind 40 quiet connections and a slow body: %.1f ms\n",
              took_s * 1000);
}

TEST(HostileClients, QuietConnectionsAreClosedAfterTheHeaderDeadlineAndSlowBodiesGet408) {
  DaemonUnderTest bench("deadline", 0.0);
  bench.start({"--header-timeout-s", "1", "--body-timeout-s", "1"});
  std::vector<std::unique_ptr<RawClient>> quiet;
  for (int i = 0; i < 30; ++i) quiet.push_back(std::make_unique<RawClient>(bench.port()));
  RawClient partial_header(bench.port());
  partial_header.send("GET /api/v1/runs HTTP/1.1\r\nHost: 127.0.0.1\r\n");
  RawClient slow_body(bench.port());
  slow_body.send("POST /api/v1/runs HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer " +
                 bench.token() + "\r\nContent-Length: 100\r\n\r\n{");
  const auto opened = std::chrono::steady_clock::now();

  // The API answers meanwhile.
  EXPECT_EQ(bench.api().get("/api/v1/runs").status, 200);

  const std::string body_answer = slow_body.receive(5s, "}\n");
  EXPECT_EQ(status_of(body_answer), 408) << body_answer;
  EXPECT_NE(body_answer.find("\"error\": \"the request body did not arrive within 1 s\""),
            std::string::npos)
      << body_answer;
  const std::string header_answer = partial_header.receive(5s, "}\n");
  EXPECT_EQ(status_of(header_answer), 408) << header_answer;
  for (auto& q : quiet) EXPECT_TRUE(q->closed_within(5s)) << "a quiet connection is dropped";
  const double all_closed_s = seconds_since(opened);
  EXPECT_GE(all_closed_s, 0.9) << "not before the deadline";
  EXPECT_LT(all_closed_s, 4.0);
  std::printf("30 quiet connections closed %.2f s after opening (deadline 1 s)\n", all_closed_s);
  EXPECT_TRUE(bench.running());
}

TEST(HostileClients, OverTheConnectionCapOnlyTheHealthProbeIsAnswered) {
  DaemonUnderTest bench("cap", 0.0);
  bench.start({"--max-connections", "8", "--header-timeout-s", "1.5"});
  // Eight take the cap, sixteen the brief places over it, ten more push out the oldest of those.
  std::vector<std::unique_ptr<RawClient>> quiet;
  for (int i = 0; i < 34; ++i) quiet.push_back(std::make_unique<RawClient>(bench.port()));
  std::this_thread::sleep_for(200ms);

  const cli::ApiClient nobody(bench.url(), "");
  const auto health = nobody.get("/api/v1/health");
  EXPECT_EQ(health.status, 200) << health.body;
  EXPECT_EQ(json::parse(health.body)["status"], "ok");
  const auto refused = bench.api().get("/api/v1/runs");
  EXPECT_EQ(refused.status, 503) << refused.body;
  EXPECT_EQ(json::parse(refused.body)["error"], "too many connections");

  // Once the quiet ones have been dropped at their deadline, everything is served again.
  for (auto& q : quiet) EXPECT_TRUE(q->closed_within(5s));
  std::this_thread::sleep_for(100ms);
  EXPECT_EQ(bench.api().get("/api/v1/runs").status, 200);
}

TEST(HostileClients, EventStreamsAreCappedPerClientAndAClosedOneFreesItsSlot) {
  DaemonUnderTest bench("streams", 0.0);
  bench.start();
  const std::string request = get_request("/api/v1/events", bench.token());
  std::vector<std::unique_ptr<RawClient>> streams;
  for (int i = 0; i < 4; ++i) {
    streams.push_back(std::make_unique<RawClient>(bench.port()));
    streams.back()->send(request);
    const std::string head = streams.back()->receive(5s, "\r\n\r\n");
    ASSERT_EQ(status_of(head), 200) << head;
    EXPECT_NE(head.find("Content-Type: text/event-stream"), std::string::npos) << head;
  }
  // Thirty-six more from the same address: refused, and the API stays up for everybody.
  for (int i = 0; i < 36; ++i) {
    RawClient extra(bench.port());
    extra.send(request);
    const std::string answer = extra.receive(5s, "}\n");
    ASSERT_EQ(status_of(answer), 429) << answer;
    EXPECT_NE(answer.find("too many event streams"), std::string::npos) << answer;
  }
  EXPECT_EQ(bench.api().get("/api/v1/runs").status, 200);

  streams.front()->close();
  streams.erase(streams.begin());
  int status = 0;
  const auto deadline = std::chrono::steady_clock::now() + test_support::within(3s);
  while (status != 200 && std::chrono::steady_clock::now() < deadline) {
    RawClient again(bench.port());
    again.send(request);
    status = status_of(again.receive(5s, "\r\n\r\n"));
    if (status != 200) std::this_thread::sleep_for(50ms);
  }
  EXPECT_EQ(status, 200) << "the closed stream's slot is free again";
}

TEST(HostileClients, EventStreamResumesAfterLastEventId) {
  DaemonUnderTest bench("resume", 0.0);
  bench.start();
  const std::string id = bench.submit(quick_sequence);
  ASSERT_EQ(bench.wait_for_end(id), "completed");

  RawClient all(bench.port());
  all.send(get_request("/api/v1/events", bench.token(), "Last-Event-ID: 0\r\n"));
  const std::string from_start = all.receive(5s, "\"completed\"");
  ASSERT_EQ(status_of(from_start), 200) << from_start;
  EXPECT_NE(from_start.find("\r\n\r\nid: 1\nevent: "), std::string::npos)
      << "the first event after the head is number 1";
  ASSERT_NE(from_start.find("\nid: 5\n"), std::string::npos);

  RawClient resumed(bench.port());
  resumed.send(get_request("/api/v1/events", bench.token(), "Last-Event-ID: 5\r\n"));
  const std::string after_five = resumed.receive(5s, "\"completed\"");
  EXPECT_NE(after_five.find("\r\n\r\nid: 6\nevent: "), std::string::npos) << after_five;
  EXPECT_EQ(after_five.find("\nid: 5\n"), std::string::npos);

  // Without Last-Event-ID, only what comes next: nothing at all for a while here.
  RawClient fresh(bench.port());
  fresh.send(get_request("/api/v1/events", bench.token()));
  const std::string nothing_yet = fresh.receive(500ms);
  EXPECT_EQ(status_of(nothing_yet), 200);
  EXPECT_EQ(nothing_yet.find("id: "), std::string::npos) << nothing_yet;
}

TEST(HostileClients, AbsurdPathsAre404Or400AndTheDaemonStaysUp) {
  DaemonUnderTest bench("paths", 0.0);
  bench.start();
  const std::string token = bench.token();
  for (const std::size_t length : {10'000u, 15'000u}) {
    RawClient c(bench.port());
    c.send(get_request("/api/v1/runs/" + std::string(length, 'a'), token));
    const std::string answer = c.receive(5s, "}\n");
    EXPECT_EQ(status_of(answer), 404) << length << ": " << answer.substr(0, 200);
    EXPECT_LT(answer.size(), 1000u) << "the path is not echoed whole";
  }
  {
    RawClient c(bench.port());
    c.send(get_request("/api/v1/runs/" + std::string(100'000, 'a'), token));
    const std::string answer = c.receive(5s, "}\n");
    const int status = status_of(answer);
    EXPECT_TRUE(status == 400 || status == 414 || status == 431) << answer.substr(0, 300);
  }
  const auto api = bench.api();
  EXPECT_EQ(api.get("/api/v1/runs/" + std::string(300, 'b') + "/report").status, 404);
  EXPECT_EQ(api.get("/api/v1/runs/..%2F..%2Fetc/report").status, 404);
  EXPECT_EQ(api.get("/api/v1/runs/-x").status, 404);
  EXPECT_EQ(api.get("/api/v1/runs/" + std::string(65, 'c')).status, 404);
  EXPECT_EQ(api.get(std::string(50, '/') + "api/v1/runs").status, 404);
  EXPECT_EQ(api.get("/api/v1/runs/abc/REPORT").status, 404);
  EXPECT_EQ(api.post("/api/v1/runs/abc/report", "").status, 404) << "no run abc";
  EXPECT_TRUE(bench.running());
  EXPECT_EQ(api.get("/api/v1/health").status, 200);
}

TEST(HostileClients, HealthNeedsNoTokenAndSaysOnlyStatusAndVersion) {
  DaemonUnderTest bench("health", 0.0);
  bench.start();
  const cli::ApiClient nobody(bench.url(), "");
  const auto health = nobody.get("/api/v1/health");
  ASSERT_EQ(health.status, 200) << health.body;
  const json body = json::parse(health.body);
  EXPECT_EQ(body, (json{{"status", "ok"}, {"version", body.at("version")}}));
  EXPECT_FALSE(body["version"].get<std::string>().empty());
  EXPECT_EQ(nobody.get("/api/v1/runs").status, 401);
  EXPECT_EQ(nobody.get("/api/v1/bench").status, 401);
  EXPECT_EQ(nobody.post("/api/v1/runs", slurp(quick_sequence)).status, 401);
  EXPECT_EQ(cli::ApiClient(bench.url(), "wrong").get("/api/v1/health").status, 200);
  RawClient stream(bench.port());
  stream.send(get_request("/api/v1/events", ""));
  EXPECT_EQ(status_of(stream.receive(5s, "}\n")), 401);
}

TEST(HostileClients, PipelinedRequestsAreAnsweredInOrderAndIdleConnectionsClosed) {
  DaemonUnderTest bench("pipeline", 0.0);
  bench.start({"--idle-timeout-s", "1"});
  RawClient c(bench.port());
  c.send(get_request("/api/v1/runs", bench.token()) + get_request("/api/v1/health", "") +
         get_request("/api/v1/nothing", bench.token()));
  const std::string answers = c.receive(5s, "no such resource: /api/v1/nothing");
  const auto first = answers.find("\"runs\"");
  const auto second = answers.find("\"status\": \"ok\"");
  const auto third = answers.find("HTTP/1.1 404");
  ASSERT_NE(first, std::string::npos) << answers;
  ASSERT_NE(second, std::string::npos) << answers;
  ASSERT_NE(third, std::string::npos) << answers;
  EXPECT_LT(first, second);
  EXPECT_LT(second, third);
  // Kept alive, then closed once idle for the idle timeout.
  const auto idle_since = std::chrono::steady_clock::now();
  EXPECT_TRUE(c.closed_within(5s));
  EXPECT_GE(seconds_since(idle_since), 0.8);
}

TEST(HostileClients, AnAnnouncedHugeBodyGets413BeforeItIsSent) {
  DaemonUnderTest bench("huge", 0.0);
  bench.start();
  RawClient c(bench.port());
  const auto sent = std::chrono::steady_clock::now();
  c.send("POST /api/v1/runs HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer " + bench.token() +
         "\r\nContent-Length: 1000000000\r\n\r\n");
  const std::string answer = c.receive(5s, "}\n");
  EXPECT_EQ(status_of(answer), 413) << answer;
  EXPECT_LT(seconds_since(sent), 1.0);
  EXPECT_NE(answer.find("over the limit of 1048576 bytes"), std::string::npos) << answer;
}

struct RawResponse {
  int status = -1;
  std::string head;
  std::string body;
};

// One HTTP response off a kept-alive connection, framed by its Content-Length.
RawResponse read_response(RawClient& c, std::string& pending) {
  const auto deadline = std::chrono::steady_clock::now() + test_support::within(5s);
  const auto more = [&] {
    pending += c.receive_some(std::chrono::duration_cast<std::chrono::milliseconds>(std::max(
        deadline - std::chrono::steady_clock::now(), std::chrono::steady_clock::duration(1ms))));
  };
  while (pending.find("\r\n\r\n") == std::string::npos && !c.peer_closed() &&
         std::chrono::steady_clock::now() < deadline)
    more();
  RawResponse r;
  const auto end = pending.find("\r\n\r\n");
  if (end == std::string::npos) return r;
  r.head = pending.substr(0, end + 4);
  r.status = status_of(r.head);
  const auto cl = r.head.find("Content-Length: ");
  const std::size_t length = cl == std::string::npos ? 0 : std::stoul(r.head.substr(cl + 16));
  while (pending.size() < end + 4 + length && !c.peer_closed() &&
         std::chrono::steady_clock::now() < deadline)
    more();
  r.body = pending.substr(end + 4, length);
  pending.erase(0, end + 4 + length);
  return r;
}

TEST(HostileClients, ABodyTheDaemonCannotReadIsA400WithAPointerOnAConnectionThatStays) {
  DaemonUnderTest bench("unreadable", 0.0);
  bench.start();
  const std::string token = bench.token();
  RawClient c(bench.port());
  std::string pending;
  for (const std::string& body :
       {std::string(R"({"schema": 1e400})"), std::string(R"({"schema": -1e400})"),
        std::string(
            R"({"schema": "calbench.sequence/1", "meter": {"nplc": 1e999}, "steps": []})")}) {
    c.send("POST /api/v1/runs HTTP/1.1\r\nHost: 127.0.0.1\r\nAuthorization: Bearer " + token +
           "\r\nContent-Type: application/json\r\nContent-Length: " + std::to_string(body.size()) +
           "\r\n\r\n" + body);
    const RawResponse r = read_response(c, pending);
    ASSERT_EQ(r.status, 400) << body << ": " << r.head << r.body;
    const json answer = json::parse(r.body);
    ASSERT_TRUE(answer.contains("error")) << r.body;
    ASSERT_TRUE(answer.contains("errors") && !answer["errors"].empty()) << r.body;
    EXPECT_TRUE(answer["errors"][0].contains("pointer")) << r.body;
    EXPECT_EQ(r.head.find("Connection: close"), std::string::npos) << "the connection stays";
  }
  c.send(get_request("/api/v1/runs", token));
  const RawResponse runs = read_response(c, pending);
  EXPECT_EQ(runs.status, 200) << runs.head << runs.body;
  EXPECT_EQ(json::parse(runs.body)["runs"].size(), 0u) << "nothing was accepted";
}

}  // namespace
}  // namespace calbench::testing
