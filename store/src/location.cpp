#include "location.hpp"

#include <algorithm>
#include <cctype>
#include <memory>

#include "calbench/base/percent_escapes.hpp"
#include "calbench/store/record_store.hpp"
#include "connections.hpp"

namespace calbench::store {

namespace {

constexpr std::string_view kSqlitePrefix = "sqlite:";
constexpr std::string_view kPostgresPrefixes[] = {"postgresql://", "postgres://"};
constexpr std::string_view kPostgresKeywordPrefix = "postgresql:";

bool starts_with(std::string_view text, std::string_view prefix) {
  return text.substr(0, prefix.size()) == prefix;
}

// The password of a URI's user info ("scheme://user:PASSWORD@host"), as written and decoded,
// found without libpq so that it is known even when libpq cannot parse the URI.
std::vector<std::string> uri_passwords(std::string_view uri) {
  const auto scheme_end = uri.find("://");
  if (scheme_end == std::string_view::npos) return {};
  std::string_view rest = uri.substr(scheme_end + 3);
  const auto authority_end = rest.find_first_of("/?");
  const std::string_view authority = rest.substr(0, authority_end);
  const auto at = authority.rfind('@');
  if (at == std::string_view::npos) return {};
  const std::string_view user_info = authority.substr(0, at);
  const auto colon = user_info.find(':');
  if (colon == std::string_view::npos || colon + 1 == user_info.size()) return {};
  const std::string_view password = user_info.substr(colon + 1);
  return {std::string(password), percent_decoded(password)};
}

// The value after every "password=" of a key=value string or a URI's query, as written.
std::vector<std::string> keyword_passwords(std::string_view text) {
  std::vector<std::string> found;
  for (std::size_t at = text.find("password"); at != std::string_view::npos;
       at = text.find("password", at + 1)) {
    std::size_t i = at + 8;
    while (i < text.size() && text[i] == ' ') ++i;
    if (i >= text.size() || text[i] != '=') continue;
    ++i;
    while (i < text.size() && text[i] == ' ') ++i;
    std::size_t end = i;
    if (i < text.size() && text[i] == '\'') {
      end = text.find('\'', i + 1);
      if (end == std::string_view::npos) end = text.size();
      found.emplace_back(text.substr(i + 1, end - i - 1));
    } else {
      end = text.find_first_of(" &", i);
      if (end == std::string_view::npos) end = text.size();
      found.emplace_back(text.substr(i, end - i));
      found.push_back(percent_decoded(found.back()));
    }
  }
  return found;
}

// The secrets found without libpq (so that they are known even where libpq cannot read the
// string), then libpq's reading of it through the PostgreSQL module: its display and the
// secrets libpq finds, or its reason why the string is malformed.
Location postgres_location(std::string conninfo) {
  Location location;
  location.backend = Location::Backend::postgresql;
  location.secrets = uri_passwords(conninfo);
  for (std::string& secret : keyword_passwords(conninfo)) location.secrets.push_back(secret);
  // Until libpq has read it, the location is named by its kind alone: the string itself may
  // hold a secret that only libpq would find (a percent-escaped keyword, a quoted password).
  location.display = "postgresql:";
  location.target = std::move(conninfo);
  return described_postgres_location(location);
}

Location sqlite_location(std::string_view path) {
  if (path.empty()) {
    throw StoreError(StoreError::Kind::bad_location,
                     "the store location names no SQLite file (sqlite:PATH)");
  }
  Location location;
  location.backend = Location::Backend::sqlite;
  location.target = std::string(path);
  location.display = std::string(kSqlitePrefix) + location.target;
  return location;
}

}  // namespace

Location parse_location(std::string_view text) {
  if (text.empty()) {
    throw StoreError(StoreError::Kind::bad_location,
                     "the store location is empty: give a path, sqlite:PATH or postgresql://...");
  }
  for (const std::string_view prefix : kPostgresPrefixes) {
    if (starts_with(text, prefix)) return postgres_location(std::string(text));
  }
  if (starts_with(text, kPostgresKeywordPrefix)) {
    const std::string_view conninfo = text.substr(kPostgresKeywordPrefix.size());
    if (conninfo.find_first_not_of(' ') == std::string_view::npos) {
      throw StoreError(StoreError::Kind::bad_location,
                       "the store location 'postgresql:' names no database: give "
                       "postgresql://HOST/DB, postgresql:service=NAME or key=value settings");
    }
    return postgres_location(std::string(conninfo));
  }
  if (starts_with(text, kSqlitePrefix)) return sqlite_location(text.substr(kSqlitePrefix.size()));
  const auto scheme_end = text.find("://");
  if (scheme_end != std::string_view::npos) {
    const std::string_view scheme = text.substr(0, scheme_end);
    const bool word = !scheme.empty() && std::all_of(scheme.begin(), scheme.end(), [](char c) {
      return std::isalnum(static_cast<unsigned char>(c)) || c == '+' || c == '-' || c == '.';
    });
    throw StoreError(StoreError::Kind::bad_location,
                     "the store location's scheme " +
                         (word ? "'" + std::string(scheme) + "'" : std::string("(unreadable)")) +
                         " is not one calbench knows: give a path, sqlite:PATH, "
                         "postgresql://... or postgresql:KEY=VALUE ...");
  }
  return sqlite_location(text);
}

}  // namespace calbench::store
