#include "calbench/store/record_store.hpp"
#include "connections.hpp"
#include "sql_record_store.hpp"

namespace calbench::store {

std::unique_ptr<sql::Connection> open_sql_connection(std::string_view location_text) {
  const Location location = parse_location(location_text);
  if (location.backend == Location::Backend::postgresql) return open_postgres_connection(location);
  return open_sqlite_connection(location);
}

std::unique_ptr<RecordStore> open_record_store(std::string_view location) {
  return std::make_unique<SqlRecordStore>(open_sql_connection(location));
}

}  // namespace calbench::store
