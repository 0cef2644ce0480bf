// calbench-sim and a calbenchd whose command line and lifetime a test controls (the HTTP and
// lifecycle tests: extra flags, SIGTERM and SIGHUP at chosen moments, restarts), plus raw
// loopback sockets for clients that misbehave on purpose.
#pragma once

#include <sys/types.h>

#include <chrono>
#include <filesystem>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "child_process.hpp"
#include "http_client.hpp"

namespace calbench::testing {

namespace fs = std::filesystem;

class DaemonUnderTest {
 public:
  // Starts calbench-sim on config/sim-bench.json (or `bench`); not the daemon yet.
  DaemonUnderTest(const std::string& name, double time_scale, nlohmann::json bench = nullptr);
  ~DaemonUnderTest();

  // Starts calbenchd on 127.0.0.1:0 with `extra` flags; throws if it does not get ready.
  void start(const std::vector<std::string>& extra = {});
  int stop();  // SIGTERM and wait: the wait status
  pid_t pid() const;
  bool running();

  std::string url() const { return url_; }
  int port() const;
  std::string token() const;
  cli::ApiClient api() const { return cli::ApiClient(url_, token()); }
  const fs::path& dir() const { return dir_; }
  fs::path data_dir() const { return dir_ / "data"; }
  fs::path log() const { return dir_ / "daemon.log"; }
  std::string submit(const fs::path& sequence) const;  // the run id (throws unless 201)
  std::string wait_for_end(const std::string& id) const;

 private:
  fs::path dir_;
  std::unique_ptr<cli::ChildProcess> sim_;
  std::unique_ptr<cli::ChildProcess> daemon_;
  std::string url_;
};

// Waits (bounded, 20 ms steps) until `file` contains `text`.
bool wait_for_text(const fs::path& file, const std::string& text,
                   std::chrono::milliseconds timeout);

// A raw TCP client on 127.0.0.1.
class RawClient {
 public:
  explicit RawClient(int port);
  ~RawClient();
  RawClient(const RawClient&) = delete;
  RawClient& operator=(const RawClient&) = delete;
  void send(const std::string& bytes);
  // Whatever arrives until `until` is in it, the peer closes, or the timeout passes.
  std::string receive(std::chrono::milliseconds timeout, const std::string& until = "");
  // True when the peer closed the connection within the timeout (what it sent is dropped).
  bool closed_within(std::chrono::milliseconds timeout);
  bool peer_closed() const { return peer_closed_; }
  void close();

 private:
  int fd_ = -1;
  bool peer_closed_ = false;
};

}  // namespace calbench::testing
