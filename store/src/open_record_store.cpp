#include <algorithm>

#include "calbench/store/record_store.hpp"
#include "connections.hpp"
#include "sql_record_store.hpp"

namespace calbench::store {

std::unique_ptr<sql::Connection> open_sql_connection(std::string_view location_text) {
  const Location location = parse_location(location_text);
  if (location.backend == Location::Backend::postgresql) return open_postgres_connection(location);
  return open_sqlite_connection(location);
}

RunHeadlines headlines_of_run(const StoredRun& run, const std::vector<ValueName>& wanted) {
  RunHeadlines headlines{run.bench_id,
                         run.run_id,
                         run.state,
                         run.sequence_name,
                         run.started_utc,
                         run.ended_utc,
                         run.equipment_override,
                         {}};
  for (const CalibratedValue& value : run.values) {
    const bool asked = std::any_of(wanted.begin(), wanted.end(), [&](const ValueName& name) {
      return name.model == value.model && name.quantity == value.quantity;
    });
    if (asked) headlines.values.push_back(value);
  }
  return headlines;
}

std::vector<RunHeadlines> RecordStore::headlines_of(std::string_view dut_serial,
                                                    const std::vector<ValueName>& wanted) const {
  std::vector<RunHeadlines> found;
  for (const StoredRun& run : runs_of(dut_serial)) found.push_back(headlines_of_run(run, wanted));
  return found;
}

std::unique_ptr<RecordStore> open_record_store(std::string_view location) {
  return std::make_unique<SqlRecordStore>(open_sql_connection(location));
}

}  // namespace calbench::store
