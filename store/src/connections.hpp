// The two implementations of sql::Connection, and opening the one a location names.
#pragma once

#include <memory>
#include <string_view>

#include "location.hpp"
#include "sql_connection.hpp"

namespace calbench::store {

// SQLite: the file is created when missing (its directory must exist); WAL mode, a busy
// timeout, foreign keys on, synchronous=FULL (DUTs, assets and certificates are in no journal).
std::unique_ptr<sql::Connection> open_sqlite_connection(const Location& location);

// PostgreSQL over libpq: the connection string as given (credentials from libpq's own
// mechanisms: a service file, PGPASSFILE or ~/.pgpass), with a connect_timeout when it names
// none. Write transactions are SERIALIZABLE. `location` is one described_postgres_location gave.
std::unique_ptr<sql::Connection> open_postgres_connection(const Location& location);

// A PostgreSQL location as libpq reads its connection string: named by what identifies the
// database and nothing that may be secret, with every secret libpq finds among its secrets; a
// malformed string is a StoreError bad_location with libpq's reason. Both go through the module
// postgres_module.hpp describes, loaded on the first call: a module that is missing or of
// another build is a StoreError bad_location naming its path.
Location described_postgres_location(const Location& location);

// Either, as the location says; throws StoreError (bad_location, unreachable, refused).
std::unique_ptr<sql::Connection> open_sql_connection(std::string_view location);

}  // namespace calbench::store
