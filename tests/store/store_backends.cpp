#include "store_backends.hpp"

#include <unistd.h>

#include <atomic>
#include <filesystem>
#include <stdexcept>

#include "connections.hpp"

namespace calbench::store::testing {

namespace {

std::atomic<int> next_number{0};

// The temporary directory of this test process's SQLite files, removed at exit.
struct SqliteDirectory {
  std::filesystem::path path;
  SqliteDirectory() {
    std::string pattern =
        (std::filesystem::temp_directory_path() / "calbench-store-XXXXXX").string();
    if (::mkdtemp(pattern.data()) == nullptr) throw std::runtime_error("mkdtemp failed");
    path = pattern;
  }
  ~SqliteDirectory() {
    std::error_code ignored;
    std::filesystem::remove_all(path, ignored);
  }
};

}  // namespace

std::string SqliteBackend::fresh_location() {
  static SqliteDirectory directory;
  return "sqlite:" +
         (directory.path / ("store-" + std::to_string(++next_number) + ".sqlite")).string();
}

test_support::PostgresCluster& PostgresBackend::cluster() {
  static test_support::PostgresCluster cluster;
  if (!cluster.running()) cluster.start();
  return cluster;
}

std::string PostgresBackend::fresh_location() {
  return "postgresql:" + cluster().create_database("store_" + std::to_string(++next_number));
}

void execute(const std::string& location, std::string_view statement) {
  const auto connection = open_sql_connection(location);
  sql::in_transaction(*connection, sql::Access::write, [&] { connection->exec(statement); });
}

std::string query_text(const std::string& location, std::string_view statement) {
  const auto connection = open_sql_connection(location);
  const sql::Rows rows = sql::in_transaction(*connection, sql::Access::read,
                                             [&] { return connection->query(statement); });
  return rows.empty() ? std::string() : rows.front().text(0);
}

}  // namespace calbench::store::testing
