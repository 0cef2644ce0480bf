#include "postgres_cluster.hpp"

#include <arpa/inet.h>
#include <fcntl.h>
#include <libpq-fe.h>
#include <netinet/in.h>
#include <pwd.h>
#include <signal.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <cerrno>
#include <chrono>
#include <cstring>
#include <fstream>
#include <sstream>
#include <stdexcept>
#include <thread>
#include <vector>

namespace calbench::test_support {

namespace fs = std::filesystem;

namespace {

const fs::path kBinaries = "/usr/lib/postgresql/15/bin";
constexpr const char* kSuperuser = "calbench";

bool is_root() { return ::geteuid() == 0; }

// A TCP port free on loopback now: it names the socket file (the server listens on no TCP).
int free_port() {
  const int fd = ::socket(AF_INET, SOCK_STREAM, 0);
  if (fd < 0) throw std::runtime_error(std::string("socket: ") + std::strerror(errno));
  sockaddr_in address{};
  address.sin_family = AF_INET;
  address.sin_addr.s_addr = htonl(INADDR_LOOPBACK);
  socklen_t length = sizeof address;
  if (::bind(fd, reinterpret_cast<sockaddr*>(&address), sizeof address) != 0 ||
      ::getsockname(fd, reinterpret_cast<sockaddr*>(&address), &length) != 0) {
    ::close(fd);
    throw std::runtime_error(std::string("no free port: ") + std::strerror(errno));
  }
  ::close(fd);
  return ntohs(address.sin_port);
}

// Runs a PostgreSQL tool (as `postgres` through runuser when we are root) and waits for it;
// its output goes to `log`. Throws when it cannot start or exits non-zero.
void run_tool(const std::string& tool, const std::vector<std::string>& args, const fs::path& log) {
  std::vector<std::string> argv;
  if (is_root()) argv = {"/usr/sbin/runuser", "-u", "postgres", "--"};
  argv.push_back((kBinaries / tool).string());
  argv.insert(argv.end(), args.begin(), args.end());
  const pid_t pid = ::fork();
  if (pid < 0) throw std::runtime_error(std::string("fork: ") + std::strerror(errno));
  if (pid == 0) {
    const int out = ::open(log.c_str(), O_WRONLY | O_CREAT | O_APPEND, 0644);
    if (out >= 0) {
      ::dup2(out, STDOUT_FILENO);
      ::dup2(out, STDERR_FILENO);
    }
    std::vector<char*> pointers;
    for (std::string& arg : argv) pointers.push_back(arg.data());
    pointers.push_back(nullptr);
    ::execv(pointers[0], pointers.data());
    ::_exit(127);
  }
  int status = 0;
  while (::waitpid(pid, &status, 0) < 0 && errno == EINTR) {
  }
  if (!WIFEXITED(status) || WEXITSTATUS(status) != 0) {
    throw std::runtime_error(tool + " failed (status " + std::to_string(status) + ")");
  }
}

bool process_alive(pid_t pid) { return ::kill(pid, 0) == 0 || errno == EPERM; }

void run_sql(const std::string& conninfo, std::string_view sql) {
  PGconn* connection = PQconnectdb(conninfo.c_str());
  if (PQstatus(connection) != CONNECTION_OK) {
    const std::string why = PQerrorMessage(connection);
    PQfinish(connection);
    throw std::runtime_error("cannot connect to the test cluster: " + why);
  }
  PQsetNoticeProcessor(
      connection, [](void*, const char*) {}, nullptr);
  PGresult* result = PQexec(connection, std::string(sql).c_str());
  const ExecStatusType status = PQresultStatus(result);
  const std::string why = PQresultErrorMessage(result);
  PQclear(result);
  PQfinish(connection);
  if (status != PGRES_COMMAND_OK && status != PGRES_TUPLES_OK) {
    throw std::runtime_error("'" + std::string(sql) + "' failed on the test cluster: " + why);
  }
}

}  // namespace

PostgresCluster::PostgresCluster(Options options) : options_(options) {}

PostgresCluster::~PostgresCluster() {
  try {
    stop();
  } catch (...) {
  }
  if (!directory_.empty()) {
    std::error_code ignored;
    fs::remove_all(directory_, ignored);
  }
}

void PostgresCluster::initialise() {
  for (const char* tool : {"initdb", "pg_ctl", "postgres"}) {
    if (!fs::exists(kBinaries / tool)) {
      throw std::runtime_error("PostgreSQL 15 is not installed: " + (kBinaries / tool).string() +
                               " is missing (Debian's postgresql-15; `make deps` installs it)");
    }
  }
  std::string pattern = (fs::temp_directory_path() / "calbench-pg-XXXXXX").string();
  if (::mkdtemp(pattern.data()) == nullptr) {
    throw std::runtime_error(std::string("mkdtemp: ") + std::strerror(errno));
  }
  directory_ = pattern;
  if (is_root()) {
    const passwd* postgres = ::getpwnam("postgres");
    if (postgres == nullptr) {
      throw std::runtime_error(
          "no user 'postgres' to run the test cluster as (postgresql-15 "
          "creates it)");
    }
    if (::chown(directory_.c_str(), postgres->pw_uid, postgres->pw_gid) != 0) {
      throw std::runtime_error("chown " + directory_.string() + ": " + std::strerror(errno));
    }
  }
  port_ = free_port();
  run_tool("initdb",
           {"-D", (directory_ / "data").string(), "-A", "trust", "-U", kSuperuser, "-N", "-E",
            "UTF8", "--locale=C.UTF-8"},
           directory_ / "initdb.log");
  // Trust for the superuser, a password for every other role (the wrong-password tests).
  std::ofstream hba(directory_ / "data" / "pg_hba.conf", std::ios::trunc);
  hba << "local all " << kSuperuser << " trust\nlocal all all scram-sha-256\n";
  initialised_ = true;
}

std::string PostgresCluster::start() {
  if (running()) return conninfo();
  if (!initialised_) initialise();
  std::string settings =
      "-k " + directory_.string() + " -p " + std::to_string(port_) + " -c listen_addresses=''";
  if (!options_.durable) settings += " -c fsync=off -c synchronous_commit=off";
  try {
    run_tool("pg_ctl",
             {"-D", (directory_ / "data").string(), "-o", settings, "-l",
              (directory_ / "server.log").string(), "-w", "-t", "60", "start"},
             directory_ / "pg_ctl.log");
  } catch (const std::exception& error) {
    throw std::runtime_error(std::string(error.what()) + "\n" + log_tail());
  }
  std::ifstream pid_file(directory_ / "data" / "postmaster.pid");
  long pid = 0;
  if (!(pid_file >> pid) || pid <= 0) {
    throw std::runtime_error("the test cluster started but wrote no postmaster.pid");
  }
  postmaster_pid_ = static_cast<pid_t>(pid);
  return conninfo();
}

void PostgresCluster::stop() {
  if (!running()) return;
  const pid_t pid = postmaster_pid_;
  postmaster_pid_ = 0;
  ::kill(pid, SIGINT);  // fast shutdown: clients are disconnected
  const auto deadline = std::chrono::steady_clock::now() + std::chrono::seconds(10);
  while (process_alive(pid) && std::chrono::steady_clock::now() < deadline) {
    std::this_thread::sleep_for(std::chrono::milliseconds(20));
  }
  if (process_alive(pid)) ::kill(pid, SIGKILL);
  // The postmaster is not our child (pg_ctl started it): it is gone once kill(pid, 0) fails.
  while (process_alive(pid)) std::this_thread::sleep_for(std::chrono::milliseconds(20));
}

std::string PostgresCluster::create_database(std::string_view name) {
  execute("CREATE DATABASE \"" + std::string(name) + "\"");
  return conninfo(name);
}

void PostgresCluster::execute(std::string_view sql, std::string_view dbname) {
  if (!running()) throw std::runtime_error("the test cluster is not running");
  run_sql(conninfo(dbname), sql);
}

std::string PostgresCluster::conninfo(std::string_view dbname, std::string_view user) const {
  return "host=" + directory_.string() + " port=" + std::to_string(port_) +
         " user=" + std::string(user) + " dbname=" + std::string(dbname);
}

std::string PostgresCluster::log_tail() const {
  std::ostringstream tail;
  for (const char* name : {"initdb.log", "pg_ctl.log", "server.log"}) {
    std::ifstream log(directory_ / name);
    if (!log) continue;
    std::vector<std::string> lines;
    for (std::string line; std::getline(log, line);) lines.push_back(line);
    const std::size_t first = lines.size() > 20 ? lines.size() - 20 : 0;
    tail << "--- " << name << "\n";
    for (std::size_t i = first; i < lines.size(); ++i) tail << lines[i] << "\n";
  }
  return tail.str();
}

}  // namespace calbench::test_support
