// The store's PostgreSQL backend as a module of its own (calbench_store_postgresql.so), loaded
// the first time a postgresql: location is opened, so that a program that never opens one
// (calbench for most of its commands, calbenchd on SQLite) does not load libpq and the shared
// libraries libpq needs (Kerberos, LDAP, TLS, SASL) when it starts. What the module exports and the
// program looks up: both sides include this header, and both are built from the same tree.
#pragma once

#include <string_view>

#include "location.hpp"
#include "sql_connection.hpp"

namespace calbench::store {

// The module's file name, and its directory relative to the directory of the running program:
// bin/../lib/calbench in the build tree and in an installed tree alike (/usr/bin/calbench and
// /usr/lib/calbench/calbench_store_postgresql.so in the package; the build says where,
// CMakeLists.txt's CALBENCH_MODULE_DIR).
inline constexpr std::string_view postgres_module_file = "calbench_store_postgresql.so";
#ifdef CALBENCH_MODULE_DIR_FROM_BIN
inline constexpr std::string_view postgres_module_dir_from_bin = CALBENCH_MODULE_DIR_FROM_BIN;
#endif

}  // namespace calbench::store

// Raised whenever sql::Connection, sql::Value, sql::Row, Location or StoreError change in a way
// that a module built before could not follow: the program refuses a module of another revision.
#define CALBENCH_STORE_POSTGRESQL_INTERFACE "1"
// What calbench_store_postgresql_build returns, for the module and the program alike
// (CALBENCH_VERSION is the project's version, given by the build).
#define CALBENCH_STORE_POSTGRESQL_BUILD \
  "calbench " CALBENCH_VERSION ", interface " CALBENCH_STORE_POSTGRESQL_INTERFACE ", " __VERSION__

extern "C" {
// "calbench VERSION, interface REVISION, COMPILER": a module is used only when this equals the
// program's own (the same interface, built by the same compiler).
const char* calbench_store_postgresql_build();
// described_postgres_location (connections.hpp), a StoreError thrown as it throws it.
void calbench_store_postgresql_describe(const calbench::store::Location& given,
                                        calbench::store::Location& described);
// A new connection to a described location (owned by the caller, deleted through its virtual
// destructor), or a thrown StoreError as the backend throws it.
calbench::store::sql::Connection* calbench_store_postgresql_connect(
    const calbench::store::Location& location);
}
