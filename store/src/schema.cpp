#include "schema.hpp"

#include <string_view>
#include <vector>

#include "calbench/store/record_store.hpp"

namespace calbench::store {

namespace {

struct Migration {
  int to_version;
  std::vector<std::string_view> statements;
};

// Each migration takes the schema from to_version - 1 to to_version; none is ever edited once
// released (a change is a new migration). Portable SQL only: TEXT, BIGINT, DOUBLE PRECISION,
// composite keys (no auto-increment, whose syntax differs), booleans as 0/1, JSON as text.
// docs/file-formats.md describes every table.
const std::vector<Migration>& migrations() {
  static const std::vector<Migration> all = {
      {1,
       {
           R"sql(CREATE TABLE duts (
  serial TEXT NOT NULL PRIMARY KEY,
  manufacturer TEXT NOT NULL, model TEXT NOT NULL, owner TEXT NOT NULL,
  customer TEXT NOT NULL, notes TEXT NOT NULL,
  registered_utc TEXT NOT NULL))sql",
           R"sql(CREATE TABLE assets (
  asset_number TEXT NOT NULL PRIMARY KEY,
  kind TEXT NOT NULL, manufacturer TEXT NOT NULL, model TEXT NOT NULL, serial TEXT NOT NULL,
  certificate_number TEXT NOT NULL, issued_date TEXT NOT NULL, due_date TEXT NOT NULL,
  stated_uncertainty TEXT,
  notes TEXT NOT NULL))sql",
           R"sql(CREATE TABLE runs (
  bench_id TEXT NOT NULL, run_id TEXT NOT NULL,
  dut_serial TEXT REFERENCES duts (serial),
  state TEXT NOT NULL, sequence_name TEXT NOT NULL,
  started_utc TEXT NOT NULL, ended_utc TEXT NOT NULL,
  equipment_override BIGINT NOT NULL,
  conditions TEXT,
  calibration_sha256 TEXT NOT NULL,
  value_lines TEXT NOT NULL,
  content TEXT NOT NULL,
  recorded_utc TEXT NOT NULL,
  PRIMARY KEY (bench_id, run_id)))sql",
           "CREATE INDEX runs_by_dut ON runs (dut_serial)",
           R"sql(CREATE TABLE run_equipment (
  bench_id TEXT NOT NULL, run_id TEXT NOT NULL, position BIGINT NOT NULL,
  instrument TEXT NOT NULL, asset_number TEXT NOT NULL, identity TEXT NOT NULL,
  due_date TEXT NOT NULL, past_due BIGINT NOT NULL,
  PRIMARY KEY (bench_id, run_id, position),
  FOREIGN KEY (bench_id, run_id) REFERENCES runs (bench_id, run_id) ON DELETE CASCADE))sql",
           R"sql(CREATE TABLE run_values (
  bench_id TEXT NOT NULL, run_id TEXT NOT NULL, position BIGINT NOT NULL,
  model TEXT NOT NULL, axis TEXT NOT NULL, quantity TEXT NOT NULL,
  value DOUBLE PRECISION NOT NULL, u DOUBLE PRECISION, expanded_u DOUBLE PRECISION,
  k DOUBLE PRECISION,
  PRIMARY KEY (bench_id, run_id, position),
  FOREIGN KEY (bench_id, run_id) REFERENCES runs (bench_id, run_id) ON DELETE CASCADE))sql",
           R"sql(CREATE TABLE certificates (
  number TEXT NOT NULL, revision BIGINT NOT NULL,
  bench_id TEXT NOT NULL, run_id TEXT NOT NULL, dut_serial TEXT NOT NULL,
  signatory TEXT NOT NULL, issued_utc TEXT NOT NULL, reason TEXT NOT NULL,
  PRIMARY KEY (number, revision)))sql",
           "CREATE INDEX certificates_by_run ON certificates (bench_id, run_id)",
           R"sql(CREATE TABLE counters (
  name TEXT NOT NULL PRIMARY KEY,
  value BIGINT NOT NULL))sql",
       }},
      // A history reads a few named values of every run of one DUT (headlines_of): the values
      // carry their run's DUT, and one index holds every column that read needs, in the order
      // it reads them, so that the read is one range of the index per value name.
      {2,
       {
           "ALTER TABLE run_values ADD COLUMN dut_serial TEXT",
           "UPDATE run_values SET dut_serial = (SELECT r.dut_serial FROM runs r WHERE r.bench_id "
           "= run_values.bench_id AND r.run_id = run_values.run_id)",
           "CREATE INDEX run_values_by_dut ON run_values (dut_serial, model, quantity, bench_id, "
           "run_id, position, axis, value, u, expanded_u, k)",
       }},
  };
  return all;
}

}  // namespace

void migrate(sql::Connection& connection) {
  sql::in_transaction(connection, sql::Access::migrate, [&] {
    connection.exec("CREATE TABLE IF NOT EXISTS schema_version (version BIGINT NOT NULL)");
    const sql::Rows rows = connection.query("SELECT version FROM schema_version");
    if (rows.size() > 1) {
      throw StoreError(StoreError::Kind::schema,
                       "the record store " + connection.location() + " is broken: its " +
                           "schema_version table holds " + std::to_string(rows.size()) +
                           " rows instead of one");
    }
    const std::int64_t found = rows.empty() ? 0 : rows.front().integer(0);
    if (found > kSchemaVersion) {
      throw StoreError(StoreError::Kind::schema,
                       "the record store " + connection.location() + " has schema version " +
                           std::to_string(found) + ", newer than this calbench's " +
                           std::to_string(kSchemaVersion) +
                           ": update calbench on this bench (a newer one wrote it)");
    }
    if (found < 0) {
      throw StoreError(StoreError::Kind::schema, "the record store " + connection.location() +
                                                     " is broken: schema version " +
                                                     std::to_string(found));
    }
    if (found == kSchemaVersion) return;
    for (const Migration& migration : migrations()) {
      if (migration.to_version <= found) continue;
      for (const std::string_view statement : migration.statements) connection.exec(statement);
    }
    if (rows.empty()) {
      connection.exec("INSERT INTO schema_version (version) VALUES ($1)",
                      {std::int64_t{kSchemaVersion}});
    } else {
      connection.exec("UPDATE schema_version SET version = $1", {std::int64_t{kSchemaVersion}});
    }
  });
}

}  // namespace calbench::store
