// A store location as open_record_store takes it, told apart into its backend and what that
// backend connects to, with a form for logs and errors that carries no secret.
#pragma once

#include <string>
#include <string_view>
#include <vector>

namespace calbench::store {

struct Location {
  enum class Backend { sqlite, postgresql };
  Backend backend = Backend::sqlite;
  std::string target;   // the SQLite file's path, or libpq's connection string (a URI or key=value)
  std::string display;  // for logs and errors: no password, no secret option
  std::vector<std::string> secrets;  // what must never appear in a message (passwords)
};

// Throws StoreError bad_location naming what cannot be used, without the location's secrets. A
// PostgreSQL location is read by libpq in the PostgreSQL module (described_postgres_location,
// connections.hpp), which this loads the first time.
Location parse_location(std::string_view text);

// `message` with every secret replaced by "***" (libpq quotes a malformed URI whole).
std::string without_secrets(std::string message, const std::vector<std::string>& secrets);

}  // namespace calbench::store
