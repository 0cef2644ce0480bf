// The two backends of the record store as the typed test suite sees them: a fresh, empty store
// location per test, and raw SQL on it (for the schema tests).
#pragma once

#include <memory>
#include <string>
#include <string_view>

#include "postgres_cluster.hpp"

namespace calbench::store::testing {

struct SqliteBackend {
  static constexpr const char* kName = "Sqlite";
  static std::string fresh_location();  // "sqlite:TMP/store-N.sqlite", no file yet
};

struct PostgresBackend {
  static constexpr const char* kName = "Postgres";
  static std::string fresh_location();  // "postgresql:host=... dbname=store_N", an empty database
  // The one cluster of this test process, started on first use, stopped at exit.
  static test_support::PostgresCluster& cluster();
};

// Runs one statement on the store at `location` through the store's own connection layer.
void execute(const std::string& location, std::string_view statement);
// The first column of the first row of a query, as text ("" without rows).
std::string query_text(const std::string& location, std::string_view statement);

}  // namespace calbench::store::testing
