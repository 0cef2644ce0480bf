// A private PostgreSQL 15 for tests: its own cluster in a temporary directory, initialised and
// run as the unprivileged user `postgres` when the tests run as root (initdb refuses root),
// listening on a Unix socket in that directory only (no TCP), stopped by its postmaster's pid,
// and the directory removed at the end. Needs Debian's postgresql-15 (`make deps` installs it):
// without its binaries start() throws, so that a test that needs the database fails.
//
//   calbench::test_support::PostgresCluster cluster;
//   const std::string conninfo = cluster.start();  // "host=DIR port=PORT user=calbench
//   dbname=postgres" const std::string db = cluster.create_database("bench_a");  // a fresh
//   database's conninfo cluster.stop();   // the server is down; the data stays (start() again
//   brings it back)
//
// The superuser `calbench` logs in without a password (trust on the socket); any other role
// must give its password (scram-sha-256), so that tests can try a wrong one.
#pragma once

#include <sys/types.h>

#include <filesystem>
#include <string>
#include <string_view>

namespace calbench::test_support {

class PostgresCluster {
 public:
  struct Options {
    // fsync off makes the cluster quick for tests; a benchmark of what reaches the disk sets
    // it on.
    bool durable = false;
  };
  PostgresCluster() : PostgresCluster(Options{}) {}
  explicit PostgresCluster(Options options);
  ~PostgresCluster();  // stop(), then the directory is removed
  PostgresCluster(const PostgresCluster&) = delete;
  PostgresCluster& operator=(const PostgresCluster&) = delete;

  // Initialises the cluster on the first call and starts the server; returns the superuser's
  // libpq connection string (key=value) to the database "postgres". Throws std::runtime_error
  // with the log's tail when something fails.
  std::string start();
  // Stops the server (fast shutdown: SIGINT to the postmaster's pid, SIGKILL when it does not
  // exit within 10 s), keeping the data. Nothing when it is not running.
  void stop();
  bool running() const { return postmaster_pid_ > 0; }

  // Creates database `name` (owned by the superuser) and returns its connection string.
  std::string create_database(std::string_view name);
  // Runs one SQL statement as the superuser on database `dbname`; throws on failure.
  void execute(std::string_view sql, std::string_view dbname = "postgres");

  // The connection string of database `dbname` as user `user` (no password in it).
  std::string conninfo(std::string_view dbname = "postgres",
                       std::string_view user = "calbench") const;
  const std::filesystem::path& directory() const { return directory_; }
  int port() const { return port_; }

 private:
  void initialise();
  std::string log_tail() const;

  Options options_;
  std::filesystem::path directory_;  // the socket, the log; data/ below it
  int port_ = 0;
  bool initialised_ = false;
  pid_t postmaster_pid_ = 0;
};

}  // namespace calbench::test_support
