// The store's tables, in SQL that SQLite and PostgreSQL both accept, and the migrations that
// bring a database of any earlier schema version (or an empty one) to this program's.
#pragma once

#include "sql_connection.hpp"

namespace calbench::store {

// The schema version this program writes and reads (schema_version.version).
inline constexpr int kSchemaVersion = 2;

// Creates or migrates the schema in one transaction (a migration is done whole or not at all;
// several processes migrating at once take turns). Throws StoreError schema when the database
// is newer than this program or its schema_version is broken.
void migrate(sql::Connection& connection);

}  // namespace calbench::store
