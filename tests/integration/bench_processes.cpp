#include "bench_processes.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <netinet/in.h>
#include <netinet/tcp.h>
#include <signal.h>
#include <sys/prctl.h>
#include <sys/socket.h>
#include <sys/time.h>
#include <sys/wait.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <chrono>
#include <cstdint>
#include <fstream>
#include <stdexcept>
#include <string_view>
#include <vector>

#include "loopback_listener.hpp"
#include "test_time.hpp"

namespace calbench::testing {

using nlohmann::json;

std::string slurp(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw std::runtime_error("cannot read " + p.string());
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

json read_json(const fs::path& p) { return json::parse(slurp(p)); }

namespace {

constexpr std::string_view probe_row =
    "2,35,X,350,350,0,1.0,2.0,3.0,0.1,0.1,0.1,5,0.98,0.17,0.0,12.3\n";

// One append and its fdatasync; the milliseconds the fdatasync took, < 0 on an error.
double timed_sync(int fd) {
  if (::write(fd, probe_row.data(), probe_row.size()) != ssize_t(probe_row.size())) return -1;
  const auto t0 = std::chrono::steady_clock::now();
  if (::fdatasync(fd) != 0) return -1;
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

SyncLatency latency_of(std::vector<double> ms) {
  if (ms.empty()) return {};
  std::sort(ms.begin(), ms.end());
  return {ms[ms.size() / 2], ms[std::size_t(0.9 * double(ms.size()))]};
}

}  // namespace

SyncProbe::SyncProbe(const fs::path& dir, std::chrono::milliseconds every)
    : file_(dir / ("fdatasync-probe-" + std::to_string(::getpid()))) {
  thread_ = std::thread([this, every] {
    const int fd = ::open(file_.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0600);
    if (fd < 0) return;
    while (!stopping_) {
      const double t = timed_sync(fd);
      if (t < 0) break;
      ms_.push_back(t);
      std::this_thread::sleep_for(every);  // a sample now and then, not a load on the disk
    }
    ::close(fd);
  });
}

SyncProbe::~SyncProbe() { stop(); }

SyncLatency SyncProbe::stop() {
  stopping_ = true;
  if (thread_.joinable()) thread_.join();
  std::error_code ignored;
  fs::remove(file_, ignored);
  return latency_of(ms_);
}

WakeLatency measure_wake_latency(int rounds, std::chrono::milliseconds silence) {
  using Clock = std::chrono::steady_clock;
  const auto ms_since = [](Clock::time_point t0) {
    return std::chrono::duration<double, std::milli>(Clock::now() - t0).count();
  };
  WakeLatency result;
  std::vector<double> sleeps;
  std::thread sleeper([&] {
    ::prctl(PR_SET_TIMERSLACK, 1UL, 0UL, 0UL, 0UL);
    for (int i = 0; i < rounds; ++i) {
      const auto due = Clock::now() + silence;
      std::this_thread::sleep_until(due);
      sleeps.push_back(ms_since(due));
    }
  });
  sleeper.join();
  result.sleep_late = latency_of(sleeps);

  int client = -1, served = -1;
  try {
    const LoopbackListener listener;
    sockaddr_in address{};
    address.sin_family = AF_INET;
    address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
    address.sin_port = htons(std::uint16_t(listener.port()));
    client = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
    if (client >= 0 &&
        ::connect(client, reinterpret_cast<sockaddr*>(&address), sizeof address) == 0)
      served = listener.accept();
  } catch (const std::runtime_error&) {
  }
  if (served < 0) {
    if (client >= 0) ::close(client);
    return result;
  }
  const int one = 1;
  ::setsockopt(client, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  ::setsockopt(served, IPPROTO_TCP, TCP_NODELAY, &one, sizeof one);
  // Never a hang: a reply that does not come within a second ends the probe.
  const timeval second{1, 0};
  ::setsockopt(client, SOL_SOCKET, SO_RCVTIMEO, &second, sizeof second);
  // Reads all of `size` bytes (a short read or EINTR goes on); false on end of file or error.
  const auto read_all = [](int fd, char* b, std::size_t size) {
    for (std::size_t got = 0; got < size;) {
      const ssize_t n = ::read(fd, b + got, size - got);
      if (n < 0 && errno == EINTR) continue;
      if (n <= 0) return false;
      got += std::size_t(n);
    }
    return true;
  };
  // The echoing side answers each request at once, as an instrument's firmware would; when it
  // stops, the client's read ends too.
  std::thread echo([served, read_all] {
    char b[8];
    while (read_all(served, b, sizeof b))
      if (::write(served, b, sizeof b) != ssize_t(sizeof b)) break;
    ::shutdown(served, SHUT_RDWR);
  });
  std::vector<double> trips;
  for (int i = 0; i < rounds; ++i) {
    std::this_thread::sleep_for(silence);
    char b[8] = "READ?\n";
    const auto t0 = Clock::now();
    if (::write(client, b, sizeof b) != ssize_t(sizeof b) || !read_all(client, b, sizeof b)) break;
    trips.push_back(ms_since(t0));
  }
  ::shutdown(client, SHUT_RDWR);
  echo.join();
  ::close(client);
  ::close(served);
  result.round_trip = latency_of(trips);
  return result;
}

BenchProcesses::BenchProcesses(const std::string& name, double time_scale, json bench) {
  dir_ = fs::temp_directory_path() / ("calbench-it-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(dir_);
  fs::create_directories(dir_ / "data");
  if (bench.is_null()) bench = read_json(source_dir / "config" / "sim-bench.json");
  std::ofstream(dir_ / "bench.json") << bench.dump(2);
  char scale[32];
  std::snprintf(scale, sizeof scale, "%g", time_scale);
  time_scale_ = scale;
  sim_ = std::make_unique<cli::ChildProcess>(
      bin_dir / "calbench-sim",
      std::vector<std::string>{"--config", (dir_ / "bench.json").string(), "--time-scale", scale,
                               "--ready-file", (dir_ / "sim-ready.json").string()},
      dir_ / "sim.log");
  if (!cli::wait_for_file(dir_ / "sim-ready.json", *sim_,
                          test_support::within(std::chrono::seconds(20))))
    throw std::runtime_error("calbench-sim did not get ready: " + slurp(dir_ / "sim.log"));
  const json ready = read_json(dir_ / "sim-ready.json");
  if (ready.contains("simulation") && ready["simulation"].contains("control")) {
    const std::string c = ready["simulation"]["control"];  // tcp://HOST:PORT
    const auto colon = c.rfind(':');
    control_host_ = c.substr(6, colon - 6);
    control_port_ = std::stoi(c.substr(colon + 1));
  }
  start_daemon();
}

BenchProcesses::~BenchProcesses() {
  daemon_.reset();
  sim_.reset();
  if (!std::getenv("CALBENCH_KEEP_TEST_DIRS")) fs::remove_all(dir_);
}

void BenchProcesses::start_daemon(const std::vector<std::string>& extra) {
  fs::remove(dir_ / "daemon-ready.json");
  std::vector<std::string> args{"--config",     (dir_ / "sim-ready.json").string(),
                                "--data-dir",   data_dir().string(),
                                "--listen",     "127.0.0.1:0",
                                "--ready-file", (dir_ / "daemon-ready.json").string(),
                                "--log-level",  "debug"};
  args.insert(args.end(), extra.begin(), extra.end());
  daemon_ = std::make_unique<cli::ChildProcess>(bin_dir / "calbenchd", args, dir_ / "daemon.log");
  if (!cli::wait_for_file(dir_ / "daemon-ready.json", *daemon_,
                          test_support::within(std::chrono::seconds(20))))
    throw std::runtime_error("calbenchd did not get ready: " + slurp(dir_ / "daemon.log"));
  url_ = read_json(dir_ / "daemon-ready.json").at("url");
}

void BenchProcesses::kill_daemon() {
  ::kill(daemon_->pid(), SIGKILL);
  daemon_->stop();  // reaps it
  daemon_.reset();
}

int BenchProcesses::stop_daemon() {
  const int status = daemon_ ? daemon_->stop() : -1;
  daemon_.reset();
  return status;
}

void BenchProcesses::kill_simulator() {
  ::kill(sim_->pid(), SIGKILL);
  sim_->stop();
  sim_.reset();
}

void BenchProcesses::restart_simulator() {
  const fs::path ready = dir_ / "sim-ready-restarted.json";
  fs::remove(ready);
  sim_ = std::make_unique<cli::ChildProcess>(
      bin_dir / "calbench-sim",
      std::vector<std::string>{"--config", (dir_ / "sim-ready.json").string(), "--time-scale",
                               time_scale_, "--ready-file", ready.string()},
      dir_ / "sim-restarted.log");
  if (!cli::wait_for_file(ready, *sim_, test_support::within(std::chrono::seconds(20))))
    throw std::runtime_error("calbench-sim did not restart: " + slurp(dir_ / "sim-restarted.log"));
}

std::string BenchProcesses::token() const {
  std::string t = slurp(data_dir() / "token");
  while (!t.empty() && t.back() == '\n') t.pop_back();
  return t;
}

cli::ApiClient BenchProcesses::api() const { return cli::ApiClient(url_, token()); }

json BenchProcesses::control(const json& request) const {
  if (control_port_ == 0) throw std::runtime_error("the simulated bench has no control endpoint");
  const int fd = ::socket(AF_INET, SOCK_STREAM | SOCK_CLOEXEC, 0);
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_port = htons(std::uint16_t(control_port_));
  ::inet_pton(AF_INET, control_host_.c_str(), &address.sin_addr);
  if (::connect(fd, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0) {
    ::close(fd);
    throw std::runtime_error("cannot reach the simulator's control endpoint");
  }
  const std::string line = request.dump() + "\n";
  if (::write(fd, line.data(), line.size()) != ssize_t(line.size()))
    throw std::runtime_error("control write");
  std::string reply;
  char c;
  while (::read(fd, &c, 1) == 1 && c != '\n') reply += c;
  ::close(fd);
  return json::parse(reply);
}

std::string BenchProcesses::submit(const fs::path& sequence) const {
  const auto r = api().post("/api/v1/runs", slurp(sequence));
  if (r.status != 201)
    throw std::runtime_error("submit " + sequence.string() + ": HTTP " + std::to_string(r.status) +
                             " " + r.body);
  return json::parse(r.body).at("id");
}

std::string BenchProcesses::wait_for_end(const std::string& id) const {
  std::string state;
  const auto client = api();
  // Subscribe, then look once: a run that ended before the subscription is seen too.
  const auto terminal = [](const std::string& s) {
    return s == "completed" || s == "aborted" || s == "failed" || s == "interrupted";
  };
  client.follow_events([&](const std::string& type, const std::string& data) {
    if (type != "state") return true;
    const json e = json::parse(data);
    if (e.value("run", "") == id && terminal(e.value("state", ""))) {
      state = e["state"];
      return false;
    }
    return true;
  });
  return state;
}

}  // namespace calbench::testing
