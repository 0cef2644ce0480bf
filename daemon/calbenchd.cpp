// calbenchd: runs calibration campaigns on one bench, unattended, behind an HTTP/JSON API.
#include <fcntl.h>
#include <malloc.h>
#include <signal.h>
#include <sys/stat.h>
#include <systemd/sd-daemon.h>
#include <unistd.h>

#include <spdlog/pattern_formatter.h>
#include <spdlog/sinks/basic_file_sink.h>
#include <spdlog/sinks/stdout_sinks.h>
#include <spdlog/spdlog.h>
#include <CLI/CLI.hpp>
#include <atomic>
#include <boost/asio/io_context.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <cmath>
#include <condition_variable>
#include <filesystem>
#include <fstream>
#include <functional>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <random>
#include <thread>

#include "calbench/base/files.hpp"
#include "calbench/instruments/bench_config.hpp"
#include "calbench/instruments/wire_log.hpp"
#include "calbench/jsonio/parse.hpp"
#include "engine/bench_io.hpp"
#include "engine/event_bus.hpp"
#include "engine/manager.hpp"
#include "engine/run_files.hpp"
#include "engine/run_log.hpp"
#include "run/store_sink.hpp"
#include "run/stored_run.hpp"
#include "server/http_server.hpp"

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr int exit_bad_input = 2;

std::string read_text(const fs::path& p) {
  std::optional<std::string> text = calbench::base::read_file(p);
  if (!text) throw std::runtime_error(p.string() + ": cannot open the file for reading");
  return std::move(*text);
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

// Thrown for a bad command line or `daemon` object: the message names the flag or FILE: /pointer.
struct BadInput : std::runtime_error {
  using std::runtime_error::runtime_error;
};

struct ListenAddress {
  std::string address;  // numeric, for the server
  std::uint16_t port = 0;
  bool loopback = false;
};

// HOST:PORT or [V6]:PORT; a host name is resolved (its first IPv4 address, else its first).
// `where` names the source in messages: "--listen 127.0.0.1:8470" or "FILE: /daemon/listen".
ListenAddress parse_listen(const std::string& text, const std::string& where) {
  const auto colon = text.rfind(':');
  if (colon == std::string::npos || colon == 0)
    throw BadInput(where + ": expected HOST:PORT (port 0: any free port)");
  std::string host = text.substr(0, colon);
  const std::string port_text = text.substr(colon + 1);
  if (host.size() >= 2 && host.front() == '[' && host.back() == ']')
    host = host.substr(1, host.size() - 2);
  if (port_text.empty() || port_text.size() > 5 ||
      port_text.find_first_not_of("0123456789") != std::string::npos ||
      std::stoul(port_text) > 65535)
    throw BadInput(where + ": the port \"" + port_text + "\" is not a number from 0 to 65535");
  ListenAddress out;
  out.port = static_cast<std::uint16_t>(std::stoul(port_text));
  boost::system::error_code ec;
  auto address = boost::asio::ip::make_address(host, ec);
  if (ec) {
    boost::asio::io_context io;
    boost::asio::ip::tcp::resolver resolver(io);
    const auto results = resolver.resolve(host, port_text, ec);
    if (ec || results.empty())
      throw BadInput(where + ": cannot resolve the host \"" + host +
                     "\": " + (ec ? ec.message() : std::string("no address")));
    address = results.begin()->endpoint().address();
    for (const auto& r : results)
      if (r.endpoint().address().is_v4()) {
        address = r.endpoint().address();
        break;
      }
  }
  out.address = address.to_string();
  out.loopback = address.is_loopback();
  return out;
}

struct DaemonSettings {
  std::optional<std::string> listen;
  std::optional<std::string> token;
  std::optional<std::size_t> body_limit_bytes;
};

constexpr std::size_t min_body_limit_bytes = 1024;
constexpr std::size_t max_body_limit_bytes = std::size_t(1) << 30;

// The bench config's `daemon` object. The bench-config schema checks it first; this is the last
// line of defence, so that a wrong type is a message and exit 2, never an abort.
DaemonSettings daemon_settings_from(const json& doc, const std::string& file) {
  DaemonSettings out;
  if (!doc.is_object() || !doc.contains("daemon")) return out;
  const json& d = doc.at("daemon");
  const auto bad = [&](const std::string& key, const std::string& why) {
    return BadInput(file + ": /daemon" + (key.empty() ? "" : "/" + key) + ": " + why);
  };
  if (!d.is_object()) throw bad("", std::string("expected an object, got ") + d.type_name());
  if (d.contains("listen")) {
    const json& v = d.at("listen");
    if (!v.is_string())
      throw bad("listen", std::string("expected a string \"HOST:PORT\", got ") + v.type_name() +
                              " " + v.dump());
    out.listen = v.get<std::string>();
  }
  if (d.contains("token")) {
    const json& v = d.at("token");
    if (!v.is_string()) throw bad("token", std::string("expected a string, got ") + v.type_name());
    const std::string t = v.get<std::string>();
    if (t.empty()) throw bad("token", "the token is empty: it would let anyone drive the bench");
    for (const unsigned char c : t)
      if (c <= ' ' || c == 0x7f)
        throw bad("token",
                  "the token has a space or control character (it travels in an "
                  "HTTP header)");
    out.token = t;
  }
  if (d.contains("body_limit_bytes")) {
    const json& v = d.at("body_limit_bytes");
    if (!v.is_number_integer())
      throw bad("body_limit_bytes", std::string("expected an integer number of bytes, got ") +
                                        v.type_name() + " " + v.dump());
    const bool in_range = v.is_number_unsigned()
                              ? v.get<std::uint64_t>() >= min_body_limit_bytes &&
                                    v.get<std::uint64_t>() <= max_body_limit_bytes
                              : false;  // a negative integer
    if (!in_range)
      throw bad("body_limit_bytes", v.dump() + " is outside " +
                                        std::to_string(min_body_limit_bytes) + " to " +
                                        std::to_string(max_body_limit_bytes) + " bytes");
    out.body_limit_bytes = v.get<std::size_t>();
  }
  return out;
}

// journald reads a line's priority from a leading "<N>" (sd-daemon(3)), and strips it: with
// it, `journalctl -p warning -u calbenchd` shows the instrument retries and the faults.
class SyslogPriority : public spdlog::custom_flag_formatter {
 public:
  void format(const spdlog::details::log_msg& msg, const std::tm&,
              spdlog::memory_buf_t& dest) override {
    // trace, debug, info, warn, err, critical, off
    static constexpr const char* prefix[] = {"<7>", "<7>", "<6>", "<4>", "<3>", "<2>", "<6>"};
    const char* p = prefix[std::min<int>(msg.level, 6)];
    dest.append(p, p + 3);
  }
  std::unique_ptr<custom_flag_formatter> clone() const override {
    return std::make_unique<SyslogPriority>();
  }
};

spdlog::level::level_enum spdlog_level(calbench::daemon::LogLevel level) {
  switch (level) {
    case calbench::daemon::LogLevel::debug:
      return spdlog::level::debug;
    case calbench::daemon::LogLevel::info:
      return spdlog::level::info;
    case calbench::daemon::LogLevel::warning:
      return spdlog::level::warn;
    case calbench::daemon::LogLevel::error:
      return spdlog::level::err;
  }
  return spdlog::level::info;
}

// Sends WATCHDOG=1 every `period` while `alive()` says so; logs once when it stops saying so.
class Watchdog {
 public:
  Watchdog(std::chrono::microseconds period, std::function<bool()> alive)
      : period_(period), alive_(std::move(alive)), thread_([this] { loop(); }) {}
  ~Watchdog() {
    {
      std::lock_guard lock(mutex_);
      stopping_ = true;
    }
    stop_.notify_all();
    thread_.join();
  }

 private:
  void loop() {
    bool late = false;
    std::unique_lock lock(mutex_);
    while (!stop_.wait_for(lock, period_, [&] { return stopping_; })) {
      if (alive_()) {
        sd_notify(0, "WATCHDOG=1");
        if (late)
          spdlog::default_logger()->warn(
              "the engine beats again: systemd's watchdog is told that calbenchd is alive");
        late = false;
      } else if (!late) {
        late = true;
        spdlog::default_logger()->error(
            "the engine has shown no heartbeat for {} s: systemd's watchdog is not told that "
            "calbenchd is alive",
            2 * double(period_.count()) / 1e6);
      }
    }
  }
  std::chrono::microseconds period_;
  std::function<bool()> alive_;
  std::mutex mutex_;
  std::condition_variable stop_;
  bool stopping_ = false;
  std::thread thread_;  // last: starts once the rest is ready
};

std::shared_ptr<spdlog::logger> make_logger(const std::string& file) {
  std::shared_ptr<spdlog::logger> logger;
  if (file.empty())
    logger = std::make_shared<spdlog::logger>("calbenchd",
                                              std::make_shared<spdlog::sinks::stderr_sink_mt>());
  else
    logger = std::make_shared<spdlog::logger>(
        "calbenchd", std::make_shared<spdlog::sinks::basic_file_sink_mt>(file));
  // journald adds its own time stamp; the priority is what a reader filters on. A file gets
  // the time (UTC) and the level's name.
  if (file.empty()) {
    auto formatter = std::make_unique<spdlog::pattern_formatter>();
    formatter->add_flag<SyslogPriority>('*').set_pattern("%*%v");
    logger->set_formatter(std::move(formatter));
  } else {
    logger->set_pattern("%Y-%m-%dT%H:%M:%S.%eZ %l %v", spdlog::pattern_time_type::utc);
  }
  // Each line reaches the file at once: a log read during a campaign, or after a crash, is whole.
  logger->flush_on(spdlog::level::trace);
  return logger;
}

// What the command line sets.
struct CommandLine {
  std::string config_path, data_dir, listen = "127.0.0.1:8470", ready_file, log_level = "info",
                                     log_file;
  bool listen_given = false;  // --listen beats the config's daemon.listen
  bool no_auto_resume = false;
  int max_auto_resumes = 3;
  std::string store;  // --store: beats the config's `store`
  double store_retry_max_s = 10;
  calbench::daemon::HttpServerOptions http;  // the limits and time-outs the flags set
};

// The command line into `out`; an exit code when the daemon must not start (--help, --version:
// 0; a bad flag: exit_bad_input).
std::optional<int> parse_command_line(int argc, char** argv, CommandLine& out) {
  CLI::App app{"calbenchd: the calbench campaign daemon"};
  double header_timeout_s = 10, body_timeout_s = 30, idle_timeout_s = 60;
  double session_idle_timeout_s = 8 * 3600;
  auto& http = out.http;
  app.add_option("--config", out.config_path, "bench config (calbench.bench/1)")->required();
  app.add_option("--data-dir", out.data_dir, "where runs and the token live")->required();
  app.add_option("--listen", out.listen,
                 "HOST:PORT of the HTTP API (port 0: any free port; a name is resolved)");
  app.add_option("--ready-file", out.ready_file,
                 "written once the API listens: its URL, pid and token file");
  app.add_option("--log-level", out.log_level, "trace, debug, info, warn, error")
      ->check(CLI::IsMember({"trace", "debug", "info", "warn", "error"}));
  app.add_option("--log-file", out.log_file, "log here instead of stderr; SIGHUP reopens it");
  app.add_option("--max-connections", http.max_connections,
                 "connections served at once; beyond, only GET /api/v1/health is answered")
      ->check(CLI::Range(1, 100000));
  app.add_option("--max-streams-per-client", http.max_streams_per_client,
                 "GET /api/v1/events streams from one address")
      ->check(CLI::Range(1, 100000));
  app.add_option("--header-timeout-s", header_timeout_s,
                 "a request's header must arrive within this (default 10)")
      ->check(CLI::Range(0.01, 3600.0));
  app.add_option("--body-timeout-s", body_timeout_s,
                 "a request's body must arrive within this after its header (default 30)")
      ->check(CLI::Range(0.01, 3600.0));
  app.add_option("--idle-timeout-s", idle_timeout_s,
                 "a kept-alive connection with no request is closed after this (default 60)")
      ->check(CLI::Range(0.01, 86400.0));
  app.add_flag("--no-auto-resume", out.no_auto_resume,
               "at start-up, leave a run that calbenchd died under interrupted "
               "(docs/operations.md)");
  app.add_option("--max-auto-resumes", out.max_auto_resumes,
                 "automatic resumes of one run in a row, without an operator's resume between "
                 "(default 3)")
      ->check(CLI::Range(1, 1000));
  app.add_option("--store", out.store,
                 "the record store: a SQLite file or postgresql://... (default: the bench "
                 "config's store, else DATA/records.sqlite; docs/operations.md)");
  app.add_option("--store-retry-max-s", out.store_retry_max_s,
                 "while the record store does not answer, the longest wait between two "
                 "attempts (default 10)")
      ->check(CLI::Range(0.01, 3600.0));
  app.add_option("--session-idle-timeout-s", session_idle_timeout_s,
                 "a dashboard session (cookie) unused for this long ends (default 28800)")
      ->check(CLI::Range(0.01, 30.0 * 86400));
  app.set_version_flag("--version", std::string("calbenchd ") + CALBENCH_VERSION);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    return app.exit(e) == 0 ? 0 : exit_bad_input;
  }
  out.listen_given = app.count("--listen") > 0;
  const auto ms = [](double s) { return std::chrono::milliseconds(std::llround(s * 1000)); };
  http.header_timeout = ms(header_timeout_s);
  http.body_timeout = ms(body_timeout_s);
  http.idle_timeout = ms(idle_timeout_s);
  http.session_idle_timeout = ms(session_idle_timeout_s);
  return std::nullopt;
}

void tune_malloc() {
  // Each thread that allocates (the engine, readings.csv's appends, the sweep calibrations, the
  // HTTP sessions) would get a malloc arena of its own, and the daemon's resident memory would
  // stack their high-water marks (docs/performance.md). Two arenas; MALLOC_ARENA_MAX in the
  // environment still decides.
  if (!std::getenv("MALLOC_ARENA_MAX")) ::mallopt(M_ARENA_MAX, 2);
  // A block of 128 KiB or more (a sweep calibration's design matrices, its text) is mapped and
  // unmapped on its own. glibc otherwise raises that threshold to the size of the largest block
  // freed, and the calibration's next matrices then come from the arena, where what they leave
  // stays resident. MALLOC_MMAP_THRESHOLD_ still decides.
  if (!std::getenv("MALLOC_MMAP_THRESHOLD_")) ::mallopt(M_MMAP_THRESHOLD, 128 * 1024);
}

// SIGTERM, SIGINT and SIGHUP blocked in this thread and every thread it starts: the main
// thread waits for them (wait_for_stop). SIGPIPE is ignored (a client that went away).
sigset_t block_signals() {
  sigset_t signals;
  sigemptyset(&signals);
  for (int s : {SIGTERM, SIGINT, SIGHUP}) sigaddset(&signals, s);
  pthread_sigmask(SIG_BLOCK, &signals, nullptr);
  ::signal(SIGPIPE, SIG_IGN);
  return signals;
}

// The bench config and where and how the API listens.
struct Configured {
  calbench::instruments::BenchConfig bench;
  std::string bench_text;
  DaemonSettings daemon_settings;
};

// Reads the bench config, settles the API's address, body limit and token into `cli.http`
// (the config's daemon.token, else DIR/token, made at first start). Throws std::exception with
// a message for the log (exit_bad_input).
Configured configure(CommandLine& cli) {
  Configured out;
  auto& http = cli.http;
  out.bench_text = read_text(cli.config_path);
  out.bench = calbench::instruments::parse_bench_config(out.bench_text, cli.config_path);
  out.daemon_settings =
      daemon_settings_from(calbench::jsonio::parse(out.bench_text), cli.config_path);
  const DaemonSettings& settings = out.daemon_settings;
  const ListenAddress where =
      settings.listen && !cli.listen_given
          ? parse_listen(*settings.listen, cli.config_path + ": /daemon/listen")
          : parse_listen(cli.listen, "--listen " + cli.listen);
  http.address = where.address;
  http.port = where.port;
  http.version = CALBENCH_VERSION;
  if (settings.body_limit_bytes) http.body_limit_bytes = *settings.body_limit_bytes;
  fs::create_directories(cli.data_dir);
  if (settings.token) {
    http.token = *settings.token;
  } else {
    if (!where.loopback)
      throw BadInput("refusing to listen on " + where.address +
                     " (not loopback) without a token in the config's daemon.token (" +
                     cli.config_path + ")");
    http.token = token_from(cli.data_dir);
  }
  return out;
}

// Every instrument exchange goes to DIR/wire.log as it happens (rotated by size: wire.log.1
// ... .3); nothing is kept in memory, so a daemon that runs for months stays flat. Throws when
// the file cannot be opened.
std::shared_ptr<calbench::instruments::WireLog> open_wire_log(const std::string& data_dir) {
  auto wire_file =
      std::make_shared<calbench::instruments::WireLogFile>(fs::path(data_dir) / "wire.log");
  auto wire_log = std::make_shared<calbench::instruments::WireLog>(0);
  wire_log->set_sink(
      [wire_file](const calbench::instruments::WireLogEntry& e) { wire_file->write(e); });
  return wire_log;
}

// The runs' lifecycle in the log, from the bus (docs/operations.md "What calbenchd logs"), and the
// systemd status: every line comes from the subscriber's one thread, so the formatter needs no
// lock.
class LifecycleLog {
 public:
  explicit LifecycleLog(calbench::daemon::EventBus& events)
      : subscriber_(
            events, [this](const calbench::daemon::Event& e) { log(e); },
            [](std::uint64_t lost) {
              spdlog::default_logger()->warn("{} events went by before the log could read them",
                                             lost);
            }) {}
  // The last lines are written before it returns.
  void stop() { subscriber_.stop(); }

 private:
  void log(const calbench::daemon::Event& e) {
    // SIGHUP replaces the default logger: hold this one while writing.
    const auto logger = spdlog::default_logger();
    for (const auto& line : formatter_.lines_for(e))
      logger->log(spdlog_level(line.level), "{}", line.text);
    note_failure(e);
    std::string status = formatter_.status();
    if (!last_failure_.empty() && status.rfind("idle", 0) == 0) status += "; " + last_failure_;
    if (status != last_status_) {
      sd_notifyf(0, "STATUS=%s", status.c_str());
      last_status_ = status;
    }
  }

  // The last run that failed, kept in the idle STATUS until the next run starts, so that
  // `systemctl status calbenchd` says why the bench stands still.
  void note_failure(const calbench::daemon::Event& e) {
    if (e.type == "started") last_failure_.clear();
    if (e.type != "state") return;
    const json d = e.data();
    if (!d.is_object() || d.value("state", "") != "failed") return;
    last_failure_ = "run " + d.value("run", "") + " failed";
    if (d.contains("error") && d["error"].is_string() && !d["error"].get<std::string>().empty())
      last_failure_ += ": " + d["error"].get<std::string>();
  }

  calbench::daemon::RunLogFormatter formatter_;
  std::string last_status_;
  std::string last_failure_;
  calbench::daemon::EventSubscriber subscriber_;  // last: starts once the rest is ready
};

std::int64_t steady_ns() {
  return std::chrono::duration_cast<std::chrono::nanoseconds>(
             std::chrono::steady_clock::now().time_since_epoch())
      .count();
}

// systemd's watchdog (WatchdogSec= in the unit): the engine's loop beats, a thread of ours
// passes the beat on as WATCHDOG=1 (docs/operations.md "systemd").
struct Heartbeat {
  std::uint64_t watchdog_usec = 0;  // 0: no watchdog
  std::atomic<std::int64_t> last_beat_ns{steady_ns()};

  Heartbeat() {
    if (sd_watchdog_enabled(0, &watchdog_usec) <= 0) watchdog_usec = 0;
  }
  // The engine's beat into `options`; with a watchdog, it beats at least 4 times per
  // WatchdogSec while it waits (1 s at most), so that the checks every WatchdogSec/2 never find
  // a waiting engine late, and a run whose calls outlast WatchdogSec is refused.
  void configure(calbench::daemon::ManagerOptions& options) {
    options.heartbeat = [this] { last_beat_ns = steady_ns(); };
    if (watchdog_usec == 0) return;
    options.heartbeat_interval_s = std::min(1.0, double(watchdog_usec) / 4e6);
    options.watchdog_s = double(watchdog_usec) / 1e6;
  }
  // The thread that tells systemd; null without a watchdog. An idle bench has no engine loop:
  // the manager answering is enough. A campaign must have beaten within WatchdogSec, else
  // systemd restarts the daemon (and the run is resumable). A manager whose lock is held
  // forever blocks the check, and systemd restarts it as well.
  std::unique_ptr<Watchdog> start(const calbench::daemon::Manager& manager) {
    if (watchdog_usec == 0) return nullptr;
    const std::int64_t limit_ns = std::int64_t(watchdog_usec) * 1000;
    return std::make_unique<Watchdog>(
        std::chrono::microseconds(watchdog_usec / 2), [this, &manager, limit_ns] {
          return !manager.campaign_running() || steady_ns() - last_beat_ns.load() < limit_ns;
        });
  }
};

void log_auto_resume(const calbench::daemon::AutoResumeReport& a) {
  if (!a.run.empty() && !a.resumed)
    spdlog::warn(
        "run {} held the bench when calbenchd ended; not resumed automatically: {}; "
        "`calbench resume {}` continues it where it can be",
        a.run, a.reason, a.run);
  else if (!a.resumed && !a.reason.empty())
    spdlog::warn("at start-up: {}", a.reason);
}

// --ready-file: the API's URL, the pid, the data directory and the token file (null when the
// token is the config's). Throws when it cannot be written.
void write_ready_file(const CommandLine& cli, const std::string& url, bool token_in_config) {
  const json ready{
      {"url", url},
      {"pid", ::getpid()},
      {"data_dir", fs::absolute(cli.data_dir).string()},
      {"token_file", token_in_config
                         ? json(nullptr)
                         : json(fs::absolute(fs::path(cli.data_dir) / "token").string())}};
  calbench::base::write_file_atomically(cli.ready_file, ready.dump(2) + "\n");
}

// Until SIGTERM or SIGINT; SIGHUP meanwhile reopens --log-file. Returns the signal's name.
const char* wait_for_stop(const sigset_t& signals, const CommandLine& cli) {
  for (;;) {
    int received = 0;
    sigwait(&signals, &received);
    if (received != SIGHUP) return received == SIGTERM ? "SIGTERM" : "SIGINT";
    if (!cli.log_file.empty()) {
      // A log that cannot be reopened (disk, permissions, a directory in its place) must not
      // end a campaign: the file already open is kept.
      try {
        auto fresh = make_logger(cli.log_file);
        spdlog::set_default_logger(fresh);
        spdlog::set_level(spdlog::level::from_str(cli.log_level));
      } catch (const std::exception& e) {
        spdlog::error(
            "SIGHUP: cannot reopen the log file {}: {}; logging on to the file "
            "opened before",
            cli.log_file, e.what());
        continue;
      }
    }
    spdlog::info("SIGHUP: log reopened");
  }
}

}  // namespace

int main(int argc, char** argv) {
  tune_malloc();
  CommandLine cli;
  if (const auto exit_code = parse_command_line(argc, argv, cli)) return *exit_code;

  // The data directory (runs, journals, wire log) is for the daemon's user and group only:
  // directories 0750, files 0640; the token file is created 0600.
  ::umask(027);
  const sigset_t signals = block_signals();

  try {
    spdlog::set_default_logger(make_logger(cli.log_file));
  } catch (const std::exception& e) {
    std::fprintf(stderr, "calbenchd: --log-file %s: cannot open it for appending: %s\n",
                 cli.log_file.c_str(), e.what());
    return exit_bad_input;
  }
  spdlog::set_level(spdlog::level::from_str(cli.log_level));

  Configured config;
  std::shared_ptr<calbench::instruments::WireLog> wire_log;
  try {
    config = configure(cli);
    wire_log = open_wire_log(cli.data_dir);
  } catch (const std::exception& e) {
    spdlog::error("{}", e.what());
    return exit_bad_input;
  }
  const auto& http = cli.http;
  calbench::daemon::EventBus events;
  LifecycleLog lifecycle(events);
  calbench::daemon::ManagerOptions manager_options{cli.data_dir, CALBENCH_VERSION,
                                                   config.bench_text};
  Heartbeat heartbeat;
  heartbeat.configure(manager_options);
  manager_options.max_auto_resumes = cli.no_auto_resume ? 0 : cli.max_auto_resumes;
  manager_options.store_location = !cli.store.empty() ? cli.store : config.bench.store.value_or("");
  manager_options.store_retry_max_s = cli.store_retry_max_s;
  std::unique_ptr<calbench::daemon::Manager> managed;
  try {
    managed = std::make_unique<calbench::daemon::Manager>(
        config.bench, manager_options,
        calbench::daemon::make_hardware_bench(config.bench, wire_log), events);
  } catch (const calbench::store::StoreError& e) {
    // A store location that can never be used (malformed, a newer schema): the daemon does
    // not start without its records. One that is only away is retried instead.
    const std::string where = !cli.store.empty()   ? std::string("--store")
                              : config.bench.store ? config.bench.source + ": /store"
                                                   : std::string("the record store");
    spdlog::error("{} {}: {}", where,
                  calbench::daemon::store_location_shown(manager_options.store_location), e.what());
    return exit_bad_input;
  }
  calbench::daemon::Manager& manager = *managed;
  try {
    calbench::daemon::prepare_sha256();
  } catch (const std::exception& e) {
    // Only the store's record of a run needs it; that record says so when it comes.
    spdlog::warn("OpenSSL's SHA-256 could not be prepared: {}", e.what());
  }
  log_auto_resume(manager.auto_resume_report());
  for (const std::string& id : manager.requeued_at_start())
    spdlog::warn("run {} had not begun measuring when calbenchd ended: it waits in the queue again",
                 id);
  std::unique_ptr<Watchdog> watchdog_thread = heartbeat.start(manager);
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
  spdlog::info("calbenchd {} on bench \"{}\": API at {}, data in {}", CALBENCH_VERSION,
               config.bench.name, url, cli.data_dir);
  if (!cli.ready_file.empty()) {
    try {
      write_ready_file(cli, url, config.daemon_settings.token.has_value());
    } catch (const std::exception& e) {
      spdlog::error("--ready-file {}: {}", cli.ready_file, e.what());
      return 1;
    }
  }
  sd_notifyf(0, "READY=1\nSTATUS=idle, API at %s", url.c_str());

  spdlog::info("{}: finishing the position, parking, stopping", wait_for_stop(signals, cli));
  sd_notify(0, "STOPPING=1");
  // No new run or command from here on (503), while GETs still show the campaign parking.
  server.refuse_mutations();
  manager.shut_down();
  manager.wait_idle();
  lifecycle.stop();  // the runs' last lines (interrupted, parked) are written first
  watchdog_thread.reset();
  events.close();
  server.stop();
  spdlog::info("stopped");
  return 0;
}
