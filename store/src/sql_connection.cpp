#include "sql_connection.hpp"

#include <charconv>
#include <chrono>
#include <cmath>
#include <random>
#include <thread>

#include "calbench/store/record_store.hpp"

namespace calbench::store::sql {

namespace {

// Enough for two writers that keep colliding on one row (a certificate counter) to get through:
// every attempt but one of them commits.
constexpr int kMaxAttempts = 40;

template <typename Number>
Number parse_number(const std::string& text, std::size_t column) {
  Number number{};
  const auto [end, error] = std::from_chars(text.data(), text.data() + text.size(), number);
  if (error != std::errc{} || end != text.data() + text.size()) {
    throw StoreError(StoreError::Kind::schema, "column " + std::to_string(column) + " holds '" +
                                                   text + "' where a number belongs");
  }
  return number;
}

}  // namespace

Value text_or_null(std::string_view text) {
  if (text.empty()) return std::monostate{};
  return std::string(text);
}

Value optional_real(const std::optional<double>& value) {
  if (!value) return std::monostate{};
  return *value;
}

const Value& Row::at(std::size_t column) const {
  if (column >= cells_.size()) {
    throw std::logic_error("result column " + std::to_string(column) + " of " +
                           std::to_string(cells_.size()));
  }
  return cells_[column];
}

bool Row::is_null(std::size_t column) const {
  return std::holds_alternative<std::monostate>(at(column));
}

void assign_text(Value& cell, std::string_view text) {
  if (auto* held = std::get_if<std::string>(&cell)) {
    held->assign(text);
  } else {
    cell.emplace<std::string>(text);
  }
}

Rows Connection::query(std::string_view statement, const Params& params) {
  Rows rows;
  each_row(statement, params, [&](const Row& row) { rows.push_back(row); });
  return rows;
}

std::string_view Row::text_view(std::size_t column) const {
  if (const auto* text = std::get_if<std::string>(&at(column))) return *text;
  return {};
}

std::string Row::text(std::size_t column) const {
  const Value& cell = at(column);
  if (const auto* text = std::get_if<std::string>(&cell)) return *text;
  if (const auto* integer = std::get_if<std::int64_t>(&cell)) return std::to_string(*integer);
  if (const auto* real = std::get_if<double>(&cell)) {
    char buffer[32];
    const auto end = std::to_chars(buffer, buffer + sizeof buffer, *real).ptr;
    return std::string(buffer, end);
  }
  return {};
}

std::int64_t Row::integer(std::size_t column) const {
  const Value& cell = at(column);
  if (const auto* integer = std::get_if<std::int64_t>(&cell)) return *integer;
  if (const auto* text = std::get_if<std::string>(&cell)) {
    return parse_number<std::int64_t>(*text, column);
  }
  if (const auto* real = std::get_if<double>(&cell)) return static_cast<std::int64_t>(*real);
  throw StoreError(StoreError::Kind::schema,
                   "column " + std::to_string(column) + " is NULL where a number belongs");
}

double Row::real(std::size_t column) const {
  const Value& cell = at(column);
  if (const auto* real = std::get_if<double>(&cell)) return *real;
  if (const auto* integer = std::get_if<std::int64_t>(&cell)) return static_cast<double>(*integer);
  if (const auto* text = std::get_if<std::string>(&cell))
    return parse_number<double>(*text, column);
  throw StoreError(StoreError::Kind::schema,
                   "column " + std::to_string(column) + " is NULL where a number belongs");
}

std::optional<double> Row::optional_real(std::size_t column) const {
  if (is_null(column)) return std::nullopt;
  return real(column);
}

void before_retry(const Connection& connection, int attempt, const std::string& why) {
  if (attempt >= kMaxAttempts) {
    throw StoreError(StoreError::Kind::unreachable,
                     "the record store at " + connection.location() + " stayed busy over " +
                         std::to_string(attempt) + " attempts: " + why);
  }
  thread_local std::minstd_rand random{std::random_device{}()};
  const int ceiling_ms = std::min(2 << std::min(attempt, 5), 50);
  std::uniform_int_distribution<int> pause_ms(1, ceiling_ms);
  std::this_thread::sleep_for(std::chrono::milliseconds(pause_ms(random)));
}

}  // namespace calbench::store::sql
