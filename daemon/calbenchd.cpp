// calbenchd: runs calibration campaigns on one bench, unattended, behind an HTTP/JSON API.
#include <fcntl.h>
#include <signal.h>
#include <sys/stat.h>
#include <systemd/sd-daemon.h>
#include <unistd.h>

#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <random>

#include "calbench/instruments/bench_config.hpp"
#include "calbench/instruments/wire_log.hpp"
#include "engine/bench_io.hpp"
#include "engine/event_bus.hpp"
#include "engine/manager.hpp"
#include "engine/run_files.hpp"
#include "server/http_server.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr int exit_bad_input = 2;

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  if (!in) throw std::runtime_error(p.string() + ": cannot open the file for reading");
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// DIR/token, made at first start with mode 0600 from the kernel's random source.
std::string token_from(const fs::path& data_dir) {
  const fs::path path = data_dir / "token";
  if (fs::exists(path)) {
    std::string t = read_text(path);
    while (!t.empty() && (t.back() == '\n' || t.back() == '\r')) t.pop_back();
    if (t.empty()) throw std::runtime_error(path.string() + ": the token file is empty");
    return t;
  }
  std::random_device rd;
  std::string t;
  for (int i = 0; i < 32; ++i) {
    char hex[3];
    std::snprintf(hex, sizeof hex, "%02x", unsigned(rd() & 0xff));
    t += hex;
  }
  const int fd = ::open(path.c_str(), O_WRONLY | O_CREAT | O_EXCL | O_CLOEXEC, 0600);
  if (fd < 0)
    throw std::runtime_error(path.string() +
                             ": cannot create the token file: " + std::strerror(errno));
  const std::string line = t + "\n";
  const bool ok = ::write(fd, line.data(), line.size()) == ssize_t(line.size());
  ::fsync(fd);
  ::close(fd);
  if (!ok) throw std::runtime_error(path.string() + ": cannot write the token file");
  return t;
}

bool is_loopback(const std::string& address) {
  return address.rfind("127.", 0) == 0 || address == "::1" || address == "localhost";
}

std::shared_ptr<spdlog::logger> make_logger(const std::string& file) {
  std::shared_ptr<spdlog::logger> logger;
  if (file.empty())
    logger = std::make_shared<spdlog::logger>("calbenchd",
                                              std::make_shared<spdlog::sinks::stderr_sink_mt>());
  else
    logger = std::make_shared<spdlog::logger>(
        "calbenchd", std::make_shared<spdlog::sinks::basic_file_sink_mt>(file));
  // journald adds its own time stamp; the level is what a reader filters on.
  logger->set_pattern(file.empty() ? "<%l> %v" : "%Y-%m-%dT%H:%M:%S.%e %l %v");
  return logger;
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"calbenchd: the calbench campaign daemon"};
  std::string config_path, data_dir, listen = "127.0.0.1:8470", ready_file, log_level = "info",
                                     log_file;
  app.add_option("--config", config_path, "bench config (calbench.bench/1)")->required();
  app.add_option("--data-dir", data_dir, "where runs and the token live")->required();
  app.add_option("--listen", listen, "HOST:PORT of the HTTP API (port 0: any free port)");
  app.add_option("--ready-file", ready_file,
                 "written once the API listens: its URL, pid and token file");
  app.add_option("--log-level", log_level, "trace, debug, info, warn, error")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error"}));
  app.add_option("--log-file", log_file, "log here instead of stderr; SIGHUP reopens it");
  app.set_version_flag("--version", std::string("calbenchd ") + CALBENCH_VERSION);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : exit_bad_input;
  }

  // The data directory (runs, journals, wire log) is for the daemon's user and group only:
  // directories 0750, files 0640; the token file is created 0600.
  ::umask(027);

  // Signals go to one thread that waits for them; every other thread has them blocked.
  sigset_t signals;
  sigemptyset(&signals);
  for (int s : {SIGTERM, SIGINT, SIGHUP}) sigaddset(&signals, s);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  ::signal(SIGPIPE, SIG_IGN);

  auto logger = make_logger(log_file);
  spdlog::set_default_logger(logger);
  spdlog::set_level(spdlog::level::from_str(log_level));

  calbench::instruments::BenchConfig bench;
  std::string bench_text;
  json daemon_settings = json::object();
  try {
    bench_text = read_text(config_path);
    bench = calbench::instruments::parse_bench_config(bench_text, config_path);
    const json doc = json::parse(bench_text);
    if (doc.contains("daemon")) daemon_settings = doc.at("daemon");
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return exit_bad_input;
  }
  if (daemon_settings.contains("listen") && !app.count("--listen"))
    listen = daemon_settings.at("listen");

  const auto colon = listen.rfind(':');
  if (colon == std::string::npos) {
    spdlog::error("--listen {}: expected HOST:PORT", listen);
    return exit_bad_input;
  }
  calbench::daemon::HttpServerOptions http;
  http.address = listen.substr(0, colon);
  if (http.address.size() > 2 && http.address.front() == '[')
    http.address = http.address.substr(1, http.address.size() - 2);
  try {
    http.port = static_cast<std::uint16_t>(std::stoi(listen.substr(colon + 1)));
  } catch (...) {
    spdlog::error("--listen {}: the port is not a number", listen);
    return exit_bad_input;
  }
  http.version = CALBENCH_VERSION;
  if (daemon_settings.contains("body_limit_bytes"))
    http.body_limit_bytes = daemon_settings.at("body_limit_bytes");

  try {
    fs::create_directories(data_dir);
    if (daemon_settings.contains("token")) {
      http.token = daemon_settings.at("token").get<std::string>();
    } else {
      if (!is_loopback(http.address)) {
        spdlog::error(
            "refusing to listen on {} (not loopback) without a token in the config's daemon.token",
            http.address);
        return exit_bad_input;
      }
      http.token = token_from(data_dir);
    }
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return exit_bad_input;
  }

  // Every instrument exchange goes to DIR/wire.log as it happens (rotated by size: wire.log.1
  // ... .3); nothing is kept in memory, so a daemon that runs for months stays flat.
  std::shared_ptr<calbench::instruments::WireLogFile> wire_file;
  try {
    wire_file =
        std::make_shared<calbench::instruments::WireLogFile>(fs::path(data_dir) / "wire.log");
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return exit_bad_input;
  }
  auto wire_log = std::make_shared<calbench::instruments::WireLog>(0);
  wire_log->set_sink(
      [wire_file](const calbench::instruments::WireLogEntry& e) { wire_file->write(e); });
  calbench::daemon::EventBus events;
  calbench::daemon::ManagerOptions manager_options{data_dir, CALBENCH_VERSION, bench_text};
  calbench::daemon::Manager manager(bench, manager_options,
                                    calbench::daemon::make_hardware_bench(bench, wire_log), events);
  calbench::daemon::HttpServer server(manager, events, http);
  try {
    server.start();
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return 1;
  }
  const std::string url =
      "http://" +
      (http.address.find(':') != std::string::npos ? "[" + http.address + "]" : http.address) +
      ":" + std::to_string(server.port());
  spdlog::info("calbenchd {} on bench \"{}\": API at {}, data in {}", CALBENCH_VERSION, bench.name,
               url, data_dir);
  if (!ready_file.empty()) {
    const json ready{
        {"url", url},
        {"pid", ::getpid()},
        {"data_dir", fs::absolute(data_dir).string()},
        {"token_file", daemon_settings.contains("token")
                           ? json(nullptr)
                           : json(fs::absolute(fs::path(data_dir) / "token").string())}};
    calbench::daemon::write_atomically(ready_file, ready.dump(2) + "\n");
  }
  sd_notify(0, "READY=1");

  for (;;) {
    int received = 0;
    sigwait(&signals, &received);
    if (received == SIGHUP) {
      if (!log_file.empty()) {
        spdlog::set_default_logger(make_logger(log_file));
        spdlog::set_level(spdlog::level::from_str(log_level));
      }
      spdlog::info("SIGHUP: log reopened");
      continue;
    }
    spdlog::info("{}: finishing the position, parking, stopping",
                 received == SIGTERM ? "SIGTERM" : "SIGINT");
    sd_notify(0, "STOPPING=1");
    break;
  }
  manager.shut_down();
  manager.wait_idle();
  events.close();
  server.stop();
  spdlog::info("stopped");
  return 0;
}
