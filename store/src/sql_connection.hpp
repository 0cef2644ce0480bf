// The little of SQL that the record store needs, behind one interface with two implementations
// (SQLite, PostgreSQL): statements with numbered parameters ($1, $2, ...), results as rows of
// typed cells, and transactions that run again when they lost a race with another writer. The
// store's logic is written once over this interface, in SQL that both databases accept.
#pragma once

#include <chrono>
#include <cstdint>
#include <functional>
#include <memory>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <type_traits>
#include <variant>
#include <vector>

namespace calbench::store::sql {

// A statement's parameter or a result's cell: NULL, an integer, a double or text.
using Value = std::variant<std::monostate, std::int64_t, double, std::string>;
using Params = std::vector<Value>;

// Text or NULL: "" stands for NULL in the columns where the store keeps "none" as NULL.
Value text_or_null(std::string_view text);
Value optional_real(const std::optional<double>& value);

class Row {
 public:
  Row() = default;
  explicit Row(std::vector<Value> cells) : cells_(std::move(cells)) {}
  std::size_t size() const { return cells_.size(); }
  bool is_null(std::size_t column) const;
  std::string text(std::size_t column) const;  // "" for NULL
  // A text cell without a copy (valid as long as the row); "" for anything but text.
  std::string_view text_view(std::size_t column) const;
  std::int64_t integer(std::size_t column) const;
  double real(std::size_t column) const;
  std::optional<double> optional_real(std::size_t column) const;
  // For a connection filling one row after the other in place.
  std::vector<Value>& cells() { return cells_; }

 private:
  const Value& at(std::size_t column) const;
  std::vector<Value> cells_;
};
using Rows = std::vector<Row>;
// Called once per result row, in order; the row is only valid during the call.
using RowHandler = std::function<void(const Row&)>;

// Sets `cell` to the text, reusing the cell's buffer when it holds text already.
void assign_text(Value& cell, std::string_view text);

// What a transaction does: read only, write, or migrate the schema (which also keeps every
// other process's migration out until it commits).
enum class Access { read, write, migrate };

// Thrown by a connection when its transaction lost a race with another (SQLite busy past its
// timeout, a PostgreSQL serialization failure or deadlock): the whole transaction may run again.
// Default visibility, as StoreError: the PostgreSQL module throws it.
class __attribute__((visibility("default"))) RetryTransaction : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class Connection {
 public:
  virtual ~Connection() = default;
  // Where it is connected, without any secret ("sqlite:/data/records.sqlite").
  virtual std::string location() const = 0;
  virtual void begin(Access access) = 0;
  virtual void commit() = 0;
  virtual void rollback() noexcept = 0;
  // A statement without result rows: the number of rows it changed. Every failure is a
  // StoreError naming the location, or RetryTransaction.
  virtual std::int64_t exec(std::string_view statement, const Params& params = {}) = 0;
  // A statement's result rows, one call of `handler` each (no copy of the whole result).
  virtual void each_row(std::string_view statement, const Params& params,
                        const RowHandler& handler) = 0;
  // Every result row.
  Rows query(std::string_view statement, const Params& params = {});
};

// Runs `work` in one transaction of `connection`: committed when it returns, rolled back when
// it throws; run again (a bounded number of times, with a short random back-off) when the
// database says it lost a race. Every other exception goes through after the rollback.
template <typename Work>
auto in_transaction(Connection& connection, Access access, Work&& work) -> decltype(work());

// The attempt loop's bookkeeping (sql_connection.cpp): waits before the attempt after
// `attempt` (from 1), or throws StoreError unreachable naming the location once the attempts
// or the time since `started` are used up (an SQLite busy wait takes its whole timeout).
void before_retry(const Connection& connection, int attempt,
                  std::chrono::steady_clock::time_point started, const std::string& why);

template <typename Work>
auto in_transaction(Connection& connection, Access access, Work&& work) -> decltype(work()) {
  const auto started = std::chrono::steady_clock::now();
  for (int attempt = 1;; ++attempt) {
    try {
      connection.begin(access);
      if constexpr (std::is_void_v<decltype(work())>) {
        work();
        connection.commit();
        return;
      } else {
        auto result = work();
        connection.commit();
        return result;
      }
    } catch (const RetryTransaction& lost) {
      connection.rollback();
      before_retry(connection, attempt, started, lost.what());
    } catch (...) {
      connection.rollback();
      throw;
    }
  }
}

}  // namespace calbench::store::sql
