// The store's PostgreSQL backend over libpq: built as the module calbench_store_postgresql.so
// (postgres_module.hpp), which only a program opening a postgresql: location loads.
#include <libpq-fe.h>

#include <array>
#include <charconv>
#include <cstring>

#include "calbench/store/record_store.hpp"
#include "postgres_module.hpp"

namespace calbench::store {

namespace {

using Kind = StoreError::Kind;

// Without a connect_timeout of its own, a location on an unreachable host would keep a bench
// waiting for the system's TCP timeout (minutes).
constexpr const char* kDefaultConnectTimeoutS = "10";
// Serialises the schema migrations of several benches that open one database at once.
constexpr const char* kMigrationLockKey = "7259031843375502622";

std::string trimmed(std::string text) {
  while (!text.empty() && (text.back() == '\n' || text.back() == ' ')) text.pop_back();
  return text;
}

bool contains(const std::string& text, std::string_view part) {
  return text.find(part) != std::string::npos;
}

// How a failed connection attempt failed, from libpq's message (it gives no SQLSTATE then).
Kind kind_of_connect_failure(const std::string& message) {
  if (contains(message, "password authentication failed") ||
      contains(message, "no password supplied") || contains(message, "authentication failed") ||
      contains(message, "permission denied") || contains(message, "pg_hba.conf") ||
      contains(message, "not permitted to log in")) {
    return Kind::refused;
  }
  if (contains(message, "does not exist") || contains(message, "invalid ") ||
      contains(message, "definition of service") || contains(message, "could not translate")) {
    return Kind::bad_location;
  }
  return Kind::unreachable;
}

// The StoreError kind of a statement's SQLSTATE (PostgreSQL's appendix A).
Kind kind_of_sqlstate(std::string_view state) {
  const std::string_view group = state.substr(0, 2);
  if (state == "23505") return Kind::duplicate;
  if (state == "23503") return Kind::not_found;
  if (group == "22" || group == "23") return Kind::invalid;
  if (group == "08" || group == "53" || group == "57" || group == "58") return Kind::unreachable;
  if (group == "28" || state == "42501" || state == "25006") return Kind::refused;
  return Kind::schema;
}

bool lost_a_race(std::string_view state) { return state == "40001" || state == "40P01"; }

std::string parameter_text(const sql::Value& value) {
  if (const auto* text = std::get_if<std::string>(&value)) return *text;
  if (const auto* integer = std::get_if<std::int64_t>(&value)) return std::to_string(*integer);
  if (const auto* real = std::get_if<double>(&value)) {
    char buffer[32];  // the shortest text that reads back as the same double
    const auto end = std::to_chars(buffer, buffer + sizeof buffer, *real).ptr;
    return std::string(buffer, end);
  }
  return {};
}

struct ConninfoOptions {
  std::vector<std::pair<std::string, std::string>> set;  // keyword, value; only those given
};

// libpq's own parse of a connection string: its options, or its message when malformed.
ConninfoOptions parsed_conninfo(const std::string& conninfo, const Location& location) {
  char* error = nullptr;
  PQconninfoOption* options = PQconninfoParse(conninfo.c_str(), &error);
  if (options == nullptr) {
    std::string why = error != nullptr ? error : "libpq cannot parse it";
    PQfreemem(error);
    while (!why.empty() && (why.back() == '\n' || why.back() == ' ')) why.pop_back();
    std::vector<std::string> secrets = location.secrets;
    secrets.push_back(conninfo);
    throw StoreError(StoreError::Kind::bad_location,
                     "the store location is not a usable PostgreSQL connection string: " +
                         without_secrets(why, secrets));
  }
  ConninfoOptions parsed;
  for (const PQconninfoOption* option = options; option->keyword != nullptr; ++option) {
    if (option->val != nullptr) parsed.set.emplace_back(option->keyword, option->val);
  }
  PQconninfoFree(options);
  return parsed;
}

// The location as libpq reads its connection string: malformed, a StoreError bad_location with
// libpq's reason; else named by what identifies the database, and nothing that may be secret
// (password, sslpassword), and with every secret libpq found among its secrets.
Location described_location(const Location& given) {
  Location location = given;
  const ConninfoOptions options = parsed_conninfo(location.target, location);
  constexpr std::string_view shown[] = {"service", "host", "hostaddr", "port", "dbname", "user"};
  std::string display = "postgresql:";
  for (const std::string_view keyword : shown) {
    for (const auto& [key, value] : options.set) {
      if (key != keyword) continue;
      display += (display.back() == ':' ? "" : " ") + key + "=" + value;
    }
  }
  for (const auto& [key, value] : options.set) {
    if (key == "password" || key == "sslpassword") location.secrets.push_back(value);
  }
  location.display = display.back() == ':' ? display + " (libpq's defaults)" : display;
  return location;
}

void ignore_notice(void*, const char*) {}

class PostgresConnection final : public sql::Connection {
 public:
  explicit PostgresConnection(const Location& location)
      : display_(location.display), secrets_(location.secrets) {
    secrets_.push_back(location.target);
    const std::array<const char*, 4> keywords = {"connect_timeout", "application_name", "dbname",
                                                 nullptr};
    const std::array<const char*, 4> values = {kDefaultConnectTimeoutS, "calbench",
                                               location.target.c_str(), nullptr};
    connection_ = PQconnectdbParams(keywords.data(), values.data(), 1);
    if (connection_ == nullptr) {
      throw StoreError(Kind::unreachable, "cannot connect to the record store " + display_ +
                                              ": libpq is out of memory");
    }
    if (PQstatus(connection_) != CONNECTION_OK) {
      const std::string why = clean(PQerrorMessage(connection_));
      PQfinish(connection_);
      connection_ = nullptr;
      const Kind kind = kind_of_connect_failure(why);
      const std::string what = kind == Kind::refused
                                   ? "the record store " + display_ + " refused the connection: "
                                   : "cannot connect to the record store " + display_ + ": ";
      throw StoreError(kind, what + why);
    }
    PQsetNoticeProcessor(connection_, ignore_notice, nullptr);
  }
  ~PostgresConnection() override {
    if (connection_ != nullptr) PQfinish(connection_);
  }

  std::string location() const override { return display_; }

  void begin(sql::Access access) override {
    if (PQstatus(connection_) != CONNECTION_OK) {
      PQreset(connection_);  // the server was restarted, or the network came back
      if (PQstatus(connection_) != CONNECTION_OK) {
        throw StoreError(Kind::unreachable, "the record store " + display_ + " does not answer: " +
                                                clean(PQerrorMessage(connection_)));
      }
    }
    switch (access) {
      case sql::Access::read:
        exec("BEGIN ISOLATION LEVEL REPEATABLE READ READ ONLY");
        break;
      case sql::Access::write:
        exec("BEGIN ISOLATION LEVEL SERIALIZABLE");
        break;
      case sql::Access::migrate:
        // READ COMMITTED: once the lock is ours, each statement sees what the previous
        // holder committed.
        exec("BEGIN");
        query(std::string("SELECT pg_advisory_xact_lock(") + kMigrationLockKey + ")");
        break;
    }
  }
  void commit() override { exec("COMMIT"); }
  void rollback() noexcept override {
    if (PQstatus(connection_) != CONNECTION_OK) return;
    if (PQtransactionStatus(connection_) == PQTRANS_IDLE) return;
    PQclear(PQexec(connection_, "ROLLBACK"));
  }

  std::int64_t exec(std::string_view statement, const sql::Params& params = {}) override {
    PGresult* result = run(statement, params);
    const char* changed = PQcmdTuples(result);
    const std::int64_t count = changed[0] == '\0' ? 0 : std::strtoll(changed, nullptr, 10);
    PQclear(result);
    return count;
  }

  void each_row(std::string_view statement, const sql::Params& params,
                const sql::RowHandler& handler) override {
    PGresult* result = run(statement, params);
    const int row_count = PQntuples(result);
    const auto column_count = static_cast<std::size_t>(PQnfields(result));
    sql::Row row;
    try {
      for (int index = 0; index < row_count; ++index) {
        std::vector<sql::Value>& cells = row.cells();
        cells.resize(column_count);
        for (std::size_t column = 0; column < column_count; ++column) {
          const int field = static_cast<int>(column);
          if (PQgetisnull(result, index, field)) {
            cells[column] = std::monostate{};
          } else {
            sql::assign_text(
                cells[column],
                std::string_view(PQgetvalue(result, index, field),
                                 static_cast<std::size_t>(PQgetlength(result, index, field))));
          }
        }
        handler(row);
      }
    } catch (...) {
      PQclear(result);
      throw;
    }
    PQclear(result);
  }

 private:
  std::string clean(const char* message) const {
    return without_secrets(trimmed(message != nullptr ? message : ""), secrets_);
  }

  // The statement's result (tuples or command OK), or a thrown StoreError / RetryTransaction.
  PGresult* run(std::string_view statement, const sql::Params& params) {
    std::vector<std::string> texts;
    std::vector<const char*> values;
    texts.reserve(params.size());
    values.reserve(params.size());
    for (const sql::Value& param : params) {
      texts.push_back(parameter_text(param));
      values.push_back(std::holds_alternative<std::monostate>(param) ? nullptr
                                                                     : texts.back().c_str());
    }
    const std::string text(statement);
    PGresult* result =
        params.empty() ? PQexec(connection_, text.c_str())
                       : PQexecParams(connection_, text.c_str(), static_cast<int>(params.size()),
                                      nullptr, values.data(), nullptr, nullptr, 0);
    const ExecStatusType status = PQresultStatus(result);
    if (status == PGRES_COMMAND_OK || status == PGRES_TUPLES_OK) return result;
    const char* sqlstate =
        result != nullptr ? PQresultErrorField(result, PG_DIAG_SQLSTATE) : nullptr;
    const std::string state = sqlstate != nullptr ? sqlstate : "";
    const std::string why =
        clean(result != nullptr ? PQresultErrorMessage(result) : PQerrorMessage(connection_));
    PQclear(result);
    if (lost_a_race(state)) throw sql::RetryTransaction(why);
    if (state.empty() || PQstatus(connection_) != CONNECTION_OK) {
      throw StoreError(Kind::unreachable,
                       "the record store " + display_ + " stopped answering: " + why);
    }
    const std::string shown = text.substr(0, 60) + (text.size() > 60 ? "..." : "");
    throw StoreError(kind_of_sqlstate(state), "the record store " + display_ + " failed: " + why +
                                                  " (SQLSTATE " + state + ", in '" + shown + "')");
  }

  std::string display_;
  std::vector<std::string> secrets_;
  PGconn* connection_ = nullptr;
};

}  // namespace

}  // namespace calbench::store

// The module's entry points (postgres_module.hpp); everything else in it is hidden.
extern "C" __attribute__((visibility("default"))) const char* calbench_store_postgresql_build() {
  return CALBENCH_STORE_POSTGRESQL_BUILD;
}

extern "C" __attribute__((visibility("default"))) void calbench_store_postgresql_describe(
    const calbench::store::Location& given, calbench::store::Location& described) {
  described = calbench::store::described_location(given);
}

extern "C" __attribute__((visibility("default"))) calbench::store::sql::Connection*
calbench_store_postgresql_connect(const calbench::store::Location& location) {
  return new calbench::store::PostgresConnection(location);
}
