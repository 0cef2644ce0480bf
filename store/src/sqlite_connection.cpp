#include <sqlite3.h>
#include <sys/stat.h>
#include <unistd.h>

#include <cerrno>
#include <cstring>
#include <filesystem>
#include <unordered_map>

#include "calbench/store/record_store.hpp"
#include "connections.hpp"

namespace calbench::store {

namespace {

using Kind = StoreError::Kind;

// Long enough for another bench process's transaction (a few statements) to finish.
constexpr int kBusyTimeoutMs = 5000;
constexpr int kCacheKiB = 32 * 1024;
constexpr long long kMmapBytes = 256LL * 1024 * 1024;

// The StoreError kind of an SQLite result code (extended codes on).
Kind kind_of(int code) {
  switch (code & 0xff) {
    case SQLITE_CONSTRAINT:
      return code == SQLITE_CONSTRAINT_FOREIGNKEY ? Kind::not_found : Kind::duplicate;
    case SQLITE_READONLY:
    case SQLITE_PERM:
    case SQLITE_AUTH:
      return Kind::refused;
    case SQLITE_IOERR:
    case SQLITE_FULL:
    case SQLITE_CANTOPEN:
    case SQLITE_PROTOCOL:
      return Kind::unreachable;
    case SQLITE_NOTADB:
      return Kind::bad_location;
    default:
      return Kind::schema;
  }
}

bool lost_a_race(int code) {
  const int primary = code & 0xff;
  return primary == SQLITE_BUSY || primary == SQLITE_LOCKED;
}

// The number of a "$N" parameter, 0 when the name is not of that form.
int parameter_number(const char* name) {
  if (name == nullptr || name[0] != '$' || name[1] == '\0') return 0;
  int number = 0;
  for (const char* c = name + 1; *c != '\0'; ++c) {
    if (*c < '0' || *c > '9') return 0;
    number = number * 10 + (*c - '0');
  }
  return number;
}

class SqliteConnection final : public sql::Connection {
 public:
  explicit SqliteConnection(const Location& location) : display_(location.display) {
    check_path(location.target);
    const int opened = sqlite3_open_v2(
        location.target.c_str(), &db_,
        SQLITE_OPEN_READWRITE | SQLITE_OPEN_CREATE | SQLITE_OPEN_NOMUTEX | SQLITE_OPEN_EXRESCODE,
        nullptr);
    if (opened != SQLITE_OK) fail_open(opened);
    sqlite3_extended_result_codes(db_, 1);
    sqlite3_busy_timeout(db_, kBusyTimeoutMs);
    try {
      const sql::Rows mode = query("PRAGMA journal_mode=WAL");
      if (mode.empty() || mode.front().text(0) != "wal") {
        throw StoreError(Kind::bad_location,
                         display_ +
                             " cannot be put in WAL mode (its file system may not "
                             "support the shared memory WAL needs)");
      }
      exec("PRAGMA foreign_keys=ON");
      exec("PRAGMA synchronous=FULL");
      // A lab's history (some tens of MB) read from memory rather than through read() calls.
      exec("PRAGMA cache_size=-" + std::to_string(kCacheKiB));
      exec("PRAGMA mmap_size=" + std::to_string(kMmapBytes));
    } catch (const StoreError& error) {
      if (error.kind() == Kind::bad_location || error.kind() == Kind::schema) {
        close();
        throw StoreError(Kind::bad_location, display_ + " is not an SQLite database (" +
                                                 std::string(error.what()) + ")");
      }
      close();
      throw;
    }
  }
  ~SqliteConnection() override { close(); }

  std::string location() const override { return display_; }

  void begin(sql::Access access) override {
    exec(access == sql::Access::read ? "BEGIN DEFERRED" : "BEGIN IMMEDIATE");
  }
  void commit() override { exec("COMMIT"); }
  void rollback() noexcept override {
    if (sqlite3_get_autocommit(db_) == 0) sqlite3_exec(db_, "ROLLBACK", nullptr, nullptr, nullptr);
  }

  std::int64_t exec(std::string_view statement, const sql::Params& params = {}) override {
    sqlite3_stmt* prepared = prepare(statement, params);
    int stepped = SQLITE_ROW;
    while (stepped == SQLITE_ROW) stepped = sqlite3_step(prepared);
    finish(prepared, stepped, statement);
    return sqlite3_changes64(db_);
  }

  void each_row(std::string_view statement, const sql::Params& params,
                const sql::RowHandler& handler) override {
    sqlite3_stmt* prepared = prepare(statement, params);
    sql::Row row;
    int stepped = sqlite3_step(prepared);
    for (; stepped == SQLITE_ROW; stepped = sqlite3_step(prepared)) {
      std::vector<sql::Value>& cells = row.cells();
      cells.resize(static_cast<std::size_t>(sqlite3_column_count(prepared)));
      for (std::size_t column = 0; column < cells.size(); ++column) {
        set_cell(cells[column], prepared, static_cast<int>(column));
      }
      try {
        handler(row);
      } catch (...) {
        sqlite3_reset(prepared);
        throw;
      }
    }
    finish(prepared, stepped, statement);
  }

 private:
  void check_path(const std::string& path) const {
    namespace fs = std::filesystem;
    std::error_code error;
    const fs::path file(path);
    if (fs::is_directory(file, error)) {
      throw StoreError(Kind::bad_location, display_ + " is a directory, not an SQLite file");
    }
    const fs::path directory = file.has_parent_path() ? file.parent_path() : fs::path(".");
    if (!fs::is_directory(directory, error)) {
      throw StoreError(Kind::bad_location,
                       display_ + ": its directory " + directory.string() + " does not exist");
    }
    const bool exists = fs::exists(file, error);
    if (::access(exists ? path.c_str() : directory.c_str(), R_OK | W_OK) != 0) {
      throw StoreError(Kind::refused, display_ + ": " + (exists ? "the file" : "its directory") +
                                          " is not writable for this user (" +
                                          std::strerror(errno) + ")");
    }
  }

  [[noreturn]] void fail_open(int code) {
    const std::string why = db_ != nullptr ? sqlite3_errmsg(db_) : sqlite3_errstr(code);
    close();
    throw StoreError(kind_of(code), "cannot open the record store " + display_ + ": " + why);
  }

  void close() noexcept {
    for (auto& [text, prepared] : statements_) sqlite3_finalize(prepared.statement);
    statements_.clear();
    if (db_ != nullptr) sqlite3_close_v2(db_);
    db_ = nullptr;
  }

  struct Prepared {
    sqlite3_stmt* statement = nullptr;
    std::vector<int> parameter_numbers;  // of each bound parameter (index - 1): its $N
  };

  // The prepared statement for `statement` (prepared once per connection), reset and bound.
  sqlite3_stmt* prepare(std::string_view statement, const sql::Params& params) {
    auto found = statements_.find(std::string(statement));
    if (found == statements_.end())
      found = statements_.emplace(statement, compile(statement)).first;
    const Prepared& prepared = found->second;
    sqlite3_reset(prepared.statement);
    sqlite3_clear_bindings(prepared.statement);
    for (std::size_t index = 0; index < prepared.parameter_numbers.size(); ++index) {
      const int number = prepared.parameter_numbers[index];
      if (static_cast<std::size_t>(number) > params.size()) {
        throw std::logic_error("parameter $" + std::to_string(number) + " of '" +
                               std::string(statement) + "' has no value");
      }
      bind(prepared.statement, static_cast<int>(index + 1),
           params[static_cast<std::size_t>(number - 1)]);
    }
    return prepared.statement;
  }

  Prepared compile(std::string_view statement) {
    Prepared prepared;
    const int code = sqlite3_prepare_v3(db_, statement.data(), static_cast<int>(statement.size()),
                                        SQLITE_PREPARE_PERSISTENT, &prepared.statement, nullptr);
    if (code != SQLITE_OK) fail(code, statement);
    const int count = sqlite3_bind_parameter_count(prepared.statement);
    for (int index = 1; index <= count; ++index) {
      const int number = parameter_number(sqlite3_bind_parameter_name(prepared.statement, index));
      if (number < 1) {
        sqlite3_finalize(prepared.statement);
        throw std::logic_error("parameter " + std::to_string(index) + " of '" +
                               std::string(statement) + "' is not of the form $N");
      }
      prepared.parameter_numbers.push_back(number);
    }
    return prepared;
  }

  void bind(sqlite3_stmt* prepared, int index, const sql::Value& value) {
    int code = SQLITE_OK;
    if (const auto* text = std::get_if<std::string>(&value)) {
      code = sqlite3_bind_text64(prepared, index, text->data(), text->size(), SQLITE_TRANSIENT,
                                 SQLITE_UTF8);
    } else if (const auto* integer = std::get_if<std::int64_t>(&value)) {
      code = sqlite3_bind_int64(prepared, index, *integer);
    } else if (const auto* real = std::get_if<double>(&value)) {
      code = sqlite3_bind_double(prepared, index, *real);
    } else {
      code = sqlite3_bind_null(prepared, index);
    }
    if (code != SQLITE_OK) fail(code, "binding a parameter");
  }

  static void set_cell(sql::Value& cell, sqlite3_stmt* prepared, int column) {
    switch (sqlite3_column_type(prepared, column)) {
      case SQLITE_INTEGER:
        cell = static_cast<std::int64_t>(sqlite3_column_int64(prepared, column));
        break;
      case SQLITE_FLOAT:
        cell = sqlite3_column_double(prepared, column);
        break;
      case SQLITE_NULL:
        cell = std::monostate{};
        break;
      default: {
        const auto* text = reinterpret_cast<const char*>(sqlite3_column_text(prepared, column));
        sql::assign_text(cell, std::string_view(text, static_cast<std::size_t>(
                                                          sqlite3_column_bytes(prepared, column))));
      }
    }
  }

  void finish(sqlite3_stmt* prepared, int stepped, std::string_view statement) {
    if (stepped == SQLITE_DONE) {
      sqlite3_reset(prepared);
      return;
    }
    sqlite3_reset(prepared);
    fail(stepped, statement);
  }

  [[noreturn]] void fail(int code, std::string_view what) {
    const std::string why = sqlite3_errmsg(db_);
    if (lost_a_race(code)) throw sql::RetryTransaction(why);
    std::string statement(what.substr(0, 60));
    throw StoreError(kind_of(code), "the record store " + display_ + " failed: " + why + " (in '" +
                                        statement + (what.size() > 60 ? "...'" : "'") + ")");
  }

  std::string display_;
  sqlite3* db_ = nullptr;
  std::unordered_map<std::string, Prepared> statements_;
};

}  // namespace

std::unique_ptr<sql::Connection> open_sqlite_connection(const Location& location) {
  return std::make_unique<SqliteConnection>(location);
}

}  // namespace calbench::store
