#include "daemon_under_test.hpp"

#include <arpa/inet.h>
#include <netinet/in.h>
#include <poll.h>
#include <signal.h>
#include <sys/socket.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <cstring>
#include <fstream>
#include <stdexcept>
#include <thread>

#include "bench_processes.hpp"
#include "test_time.hpp"

namespace calbench::testing {

using nlohmann::json;

DaemonUnderTest::DaemonUnderTest(const std::string& name, double time_scale, json bench) {
  dir_ = fs::temp_directory_path() / ("calbench-dut-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(dir_);
  fs::create_directories(dir_ / "data");
  if (bench.is_null()) bench = read_json(source_dir / "config" / "sim-bench.json");
  std::ofstream(dir_ / "bench.json") << bench.dump(2);
  char scale[32];
  std::snprintf(scale, sizeof scale, "%g", time_scale);
  sim_ = std::make_unique<cli::ChildProcess>(
      bin_dir / "calbench-sim",
      std::vector<std::string>{"--config", (dir_ / "bench.json").string(), "--time-scale", scale,
                               "--ready-file", (dir_ / "sim-ready.json").string()},
      dir_ / "sim.log");
  if (!cli::wait_for_file(dir_ / "sim-ready.json", *sim_, std::chrono::seconds(20)))
    throw std::runtime_error("calbench-sim did not get ready: " + slurp(dir_ / "sim.log"));
}

DaemonUnderTest::~DaemonUnderTest() {
  daemon_.reset();
  sim_.reset();
  if (!std::getenv("CALBENCH_KEEP_TEST_DIRS")) fs::remove_all(dir_);
}

void DaemonUnderTest::start(const std::vector<std::string>& extra) {
  fs::remove(dir_ / "daemon-ready.json");
  std::vector<std::string> args{
      "--config",     (dir_ / "sim-ready.json").string(),    "--data-dir",  data_dir().string(),
      "--ready-file", (dir_ / "daemon-ready.json").string(), "--log-level", "debug"};
  if (std::find(extra.begin(), extra.end(), "--listen") == extra.end())
    args.insert(args.end(), {"--listen", "127.0.0.1:0"});
  args.insert(args.end(), extra.begin(), extra.end());
  daemon_.reset();
  daemon_ = std::make_unique<cli::ChildProcess>(bin_dir / "calbenchd", args, log());
  if (!cli::wait_for_file(dir_ / "daemon-ready.json", *daemon_, std::chrono::seconds(20)))
    throw std::runtime_error("calbenchd did not get ready: " + slurp(log()));
  url_ = read_json(dir_ / "daemon-ready.json").at("url");
}

int DaemonUnderTest::stop() {
  const int status = daemon_ ? daemon_->stop() : -1;
  daemon_.reset();
  return status;
}

pid_t DaemonUnderTest::pid() const { return daemon_ ? daemon_->pid() : -1; }
bool DaemonUnderTest::running() { return daemon_ && daemon_->running(); }

int DaemonUnderTest::port() const { return std::stoi(url_.substr(url_.rfind(':') + 1)); }

std::string DaemonUnderTest::token() const {
  std::string t = slurp(data_dir() / "token");
  while (!t.empty() && t.back() == '\n') t.pop_back();
  return t;
}

std::string DaemonUnderTest::submit(const fs::path& sequence) const {
  const auto r = api().post("/api/v1/runs", slurp(sequence));
  if (r.status != 201)
    throw std::runtime_error("submit " + sequence.string() + ": HTTP " + std::to_string(r.status) +
                             " " + r.body);
  return json::parse(r.body).at("id");
}

std::string DaemonUnderTest::wait_for_end(const std::string& id) const {
  std::string state;
  api().follow_events([&](const std::string& type, const std::string& data) {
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

bool wait_for_text(const fs::path& file, const std::string& text,
                   std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + test_support::within(timeout);
  for (;;) {
    std::ifstream in(file, std::ios::binary);
    const std::string content((std::istreambuf_iterator<char>(in)),
                              std::istreambuf_iterator<char>());
    if (content.find(text) != std::string::npos) return true;
    if (std::chrono::steady_clock::now() > deadline) return false;
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
}

RawClient::RawClient(int port) {
  fd_ = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  if (fd_ < 0) throw std::runtime_error(std::string("socket: ") + std::strerror(errno));
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(std::uint16_t(port));
  ::inet_pton(AF_INET, "127.0.0.1", &address.sin_addr);
  if (::connect(fd_, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0)
    throw std::runtime_error(std::string("connect: ") + std::strerror(errno));
}

RawClient::~RawClient() { close(); }

void RawClient::close() {
  if (fd_ >= 0) ::close(fd_);
  fd_ = -1;
}

void RawClient::send(const std::string& bytes) {
  std::size_t done = 0;
  while (done < bytes.size()) {
    const ssize_t n = ::send(fd_, bytes.data() + done, bytes.size() - done, MSG_NOSIGNAL);
    if (n <= 0) throw std::runtime_error(std::string("send: ") + std::strerror(errno));
    done += std::size_t(n);
  }
}

std::string RawClient::receive(std::chrono::milliseconds timeout, const std::string& until) {
  std::string out;
  const auto deadline = std::chrono::steady_clock::now() + test_support::within(timeout);
  while (!peer_closed_ && (until.empty() || out.find(until) == std::string::npos)) {
    const auto left = std::chrono::duration_cast<std::chrono::milliseconds>(
        deadline - std::chrono::steady_clock::now());
    if (left.count() <= 0) break;
    pollfd p{fd_, POLLIN, 0};
    if (::poll(&p, 1, int(left.count())) <= 0) break;
    char buffer[65536];
    const ssize_t n = ::recv(fd_, buffer, sizeof buffer, 0);
    if (n <= 0) {
      peer_closed_ = true;
      break;
    }
    out.append(buffer, std::size_t(n));
  }
  return out;
}

std::string RawClient::receive_some(std::chrono::milliseconds timeout) {
  pollfd p{fd_, POLLIN, 0};
  if (peer_closed_ || ::poll(&p, 1, int(timeout.count())) <= 0) return "";
  char buffer[65536];
  const ssize_t n = ::recv(fd_, buffer, sizeof buffer, 0);
  if (n <= 0) {
    peer_closed_ = true;
    return "";
  }
  return std::string(buffer, std::size_t(n));
}

bool RawClient::closed_within(std::chrono::milliseconds timeout) {
  const auto deadline = std::chrono::steady_clock::now() + test_support::within(timeout);
  while (!peer_closed_ && std::chrono::steady_clock::now() < deadline) receive(timeout);
  return peer_closed_;
}

}  // namespace calbench::testing
