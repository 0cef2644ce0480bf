#include "sql_record_store.hpp"

#include <algorithm>
#include <chrono>
#include <tuple>
#include <unordered_map>

#include "calbench/base/time_text.hpp"
#include "schema.hpp"
#include "stored_content.hpp"

namespace calbench::store {

namespace {

using Kind = StoreError::Kind;
using sql::Access;
using sql::Params;
using sql::Row;
using sql::Rows;

// Rows per INSERT of several rows: well below SQLite's limit of bound parameters.
constexpr std::size_t kRowsPerInsert = 50;

std::string now_utc() { return base::iso_utc(std::chrono::system_clock::now()); }

std::string text(std::string_view view) { return std::string(view); }

std::string of_run(std::string_view bench_id, std::string_view run_id) {
  return "run '" + text(run_id) + "' of bench '" + text(bench_id) + "'";
}

// INSERT of `rows` (each with the same number of values) in statements of several rows each.
void insert_rows(sql::Connection& connection, std::string_view head,
                 const std::vector<Params>& rows) {
  for (std::size_t first = 0; first < rows.size(); first += kRowsPerInsert) {
    const std::size_t last = std::min(rows.size(), first + kRowsPerInsert);
    std::string statement(head);
    Params params;
    for (std::size_t row = first; row < last; ++row) {
      statement += row == first ? " (" : ", (";
      for (std::size_t column = 0; column < rows[row].size(); ++column) {
        params.push_back(rows[row][column]);
        statement += (column == 0 ? "$" : ", $") + std::to_string(params.size());
      }
      statement += ")";
    }
    connection.exec(statement, params);
  }
}

nlohmann::json json_or_null(const Row& row, std::size_t column, const std::string& what) {
  if (row.is_null(column)) return nullptr;
  try {
    return nlohmann::json::parse(row.text(column));
  } catch (const nlohmann::json::exception& error) {
    throw StoreError(Kind::schema, what + " is not JSON in the store: " + error.what());
  }
}

sql::Value json_text(const nlohmann::json& value) {
  if (value.is_null()) return std::monostate{};
  return value.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

constexpr std::string_view kRunColumns =
    "bench_id, run_id, dut_serial, state, sequence_name, started_utc, ended_utc, "
    "equipment_override, conditions, calibration_sha256, value_lines";

StoredRun run_of(const Row& row) {
  StoredRun run;
  run.bench_id = row.text(0);
  run.run_id = row.text(1);
  run.dut_serial = row.text(2);
  run.state = row.text(3);
  run.sequence_name = row.text(4);
  run.started_utc = row.text(5);
  run.ended_utc = row.text(6);
  run.equipment_override = row.integer(7) != 0;
  run.conditions = json_or_null(row, 8, "the conditions of " + of_run(run.bench_id, run.run_id));
  run.calibration_sha256 = row.text(9);
  run.values = values_of_lines(row.text_view(10), of_run(run.bench_id, run.run_id));
  return run;
}

constexpr std::string_view kDutColumns =
    "serial, manufacturer, model, owner, customer, notes, registered_utc";

Dut dut_of(const Row& row) {
  return Dut{row.text(0), row.text(1), row.text(2), row.text(3),
             row.text(4), row.text(5), row.text(6)};
}

constexpr std::string_view kAssetColumns =
    "asset_number, kind, manufacturer, model, serial, certificate_number, issued_date, due_date, "
    "stated_uncertainty, notes";

Asset asset_of(const Row& row) {
  Asset asset;
  asset.asset_number = row.text(0);
  asset.kind = row.text(1);
  asset.manufacturer = row.text(2);
  asset.model = row.text(3);
  asset.serial = row.text(4);
  asset.certificate_number = row.text(5);
  asset.issued_date = row.text(6);
  asset.due_date = row.text(7);
  asset.stated_uncertainty =
      json_or_null(row, 8, "the stated_uncertainty of asset '" + asset.asset_number + "'");
  asset.notes = row.text(9);
  return asset;
}

constexpr std::string_view kCertificateColumns =
    "number, revision, bench_id, run_id, dut_serial, signatory, issued_utc, reason";

Certificate certificate_of(const Row& row) {
  Certificate certificate;
  certificate.number = row.text(0);
  certificate.revision = static_cast<int>(row.integer(1));
  certificate.bench_id = row.text(2);
  certificate.run_id = row.text(3);
  certificate.dut_serial = row.text(4);
  certificate.signatory = row.text(5);
  certificate.issued_utc = row.text(6);
  certificate.reason = row.text(7);
  return certificate;
}

std::vector<Certificate> certificates_in(const Rows& rows) {
  std::vector<Certificate> found;
  for (const Row& row : rows) found.push_back(certificate_of(row));
  // In C++ rather than ORDER BY: a PostgreSQL database's collation may order text otherwise.
  std::sort(found.begin(), found.end(), [](const Certificate& a, const Certificate& b) {
    return std::tie(a.issued_utc, a.number, a.revision) <
           std::tie(b.issued_utc, b.number, b.revision);
  });
  return found;
}

void insert_certificate(sql::Connection& connection, const Certificate& certificate) {
  connection.exec("INSERT INTO certificates (" + text(kCertificateColumns) +
                      ") VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
                  {certificate.number, std::int64_t{certificate.revision}, certificate.bench_id,
                   certificate.run_id, certificate.dut_serial, certificate.signatory,
                   certificate.issued_utc, certificate.reason});
}

// The runs of one DUT with the values named in `wanted`: the runs' own columns, then the wanted
// values from run_values_by_dut alone (one range of the index per name), never the packed
// value_lines of every model.
std::vector<RunHeadlines> headlines_where_dut(sql::Connection& db, const std::string& serial,
                                              const std::vector<ValueName>& wanted) {
  std::vector<RunHeadlines> runs;
  std::unordered_map<std::string, std::size_t> index_of;
  db.each_row(
      "SELECT bench_id, run_id, state, sequence_name, started_utc, ended_utc, equipment_override "
      "FROM runs WHERE dut_serial = $1",
      {serial}, [&](const Row& row) {
        runs.push_back(RunHeadlines{row.text(0),
                                    row.text(1),
                                    row.text(2),
                                    row.text(3),
                                    row.text(4),
                                    row.text(5),
                                    row.integer(6) != 0,
                                    {}});
        index_of.emplace(runs.back().bench_id + '\n' + runs.back().run_id, runs.size() - 1);
      });
  if (runs.empty() || wanted.empty()) return runs;
  // Each run's values with their position in the run, put in the run's order below.
  std::vector<std::vector<std::pair<std::int64_t, CalibratedValue>>> found(runs.size());
  std::string key;
  // Each name once, however often it is asked for.
  std::vector<ValueName> names;
  for (const ValueName& name : wanted)
    if (std::none_of(names.begin(), names.end(), [&](const ValueName& n) {
          return n.model == name.model && n.quantity == name.quantity;
        }))
      names.push_back(name);
  for (const ValueName& name : names) {
    // The index gives a run's rows of one name together (its axes): the run of the row before
    // is looked at first.
    std::size_t last_run = runs.size();
    db.each_row(
        "SELECT bench_id, run_id, position, axis, value, u, expanded_u, k FROM run_values WHERE "
        "dut_serial = $1 AND model = $2 AND quantity = $3",
        {serial, name.model, name.quantity}, [&](const Row& row) {
          const std::string_view bench_id = row.text_view(0), run_id = row.text_view(1);
          if (last_run == runs.size() || runs[last_run].bench_id != bench_id ||
              runs[last_run].run_id != run_id) {
            key.assign(bench_id);
            key += '\n';
            key += run_id;
            const auto at = index_of.find(key);
            if (at == index_of.end())
              return;  // not possible in one transaction: the run's rows go together
            last_run = at->second;
          }
          auto& values = found[last_run];
          if (values.empty()) values.reserve(3 * names.size());  // each name on every axis
          values.emplace_back(
              row.integer(2),
              CalibratedValue{name.model, row.text(3), name.quantity, row.real(4),
                              row.optional_real(5), row.optional_real(6), row.optional_real(7)});
        });
  }
  for (std::size_t i = 0; i < runs.size(); ++i) {
    std::sort(found[i].begin(), found[i].end(),
              [](const auto& a, const auto& b) { return a.first < b.first; });
    runs[i].values.reserve(found[i].size());
    for (auto& [position, value] : found[i]) runs[i].values.push_back(std::move(value));
  }
  return runs;
}

}  // namespace

SqlRecordStore::SqlRecordStore(std::unique_ptr<sql::Connection> connection)
    : connection_(std::move(connection)) {
  migrate(*connection_);
}

std::string SqlRecordStore::location() const { return connection_->location(); }

bool SqlRecordStore::record_run(const StoredRun& run) {
  check_run(run);
  const std::string content = content_of(run);
  const std::scoped_lock lock(mutex_);
  return sql::in_transaction(*connection_, Access::write,
                             [&] { return record_run_in_transaction(run, content); });
}

std::size_t SqlRecordStore::record_runs(const std::vector<StoredRun>& runs) {
  std::vector<std::string> contents;
  for (const StoredRun& run : runs) {
    check_run(run);
    contents.push_back(content_of(run));
  }
  const std::scoped_lock lock(mutex_);
  return sql::in_transaction(*connection_, Access::write, [&] {
    std::size_t changed = 0;
    for (std::size_t i = 0; i < runs.size(); ++i) {
      if (record_run_in_transaction(runs[i], contents[i])) ++changed;
    }
    return changed;
  });
}

bool SqlRecordStore::record_run_in_transaction(const StoredRun& run, const std::string& content) {
  sql::Connection& db = *connection_;
  const Params key = {run.bench_id, run.run_id};
  const Rows held = db.query("SELECT content FROM runs WHERE bench_id = $1 AND run_id = $2", key);
  if (!held.empty() && held.front().text(0) == content) return false;
  if (!run.dut_serial.empty() &&
      db.query("SELECT serial FROM duts WHERE serial = $1", {run.dut_serial}).empty()) {
    throw StoreError(Kind::not_found, of_run(run.bench_id, run.run_id) + " names DUT '" +
                                          run.dut_serial +
                                          "', which the store does not know: register it first");
  }
  if (!held.empty()) {
    db.exec("DELETE FROM run_values WHERE bench_id = $1 AND run_id = $2", key);
    db.exec("DELETE FROM run_equipment WHERE bench_id = $1 AND run_id = $2", key);
    db.exec("DELETE FROM runs WHERE bench_id = $1 AND run_id = $2", key);
  }
  db.exec("INSERT INTO runs (" + text(kRunColumns) +
              ", content, recorded_utc) VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, "
              "$12, $13)",
          {run.bench_id, run.run_id, sql::text_or_null(run.dut_serial), run.state,
           run.sequence_name, run.started_utc, run.ended_utc,
           std::int64_t{run.equipment_override ? 1 : 0}, json_text(run.conditions),
           run.calibration_sha256, value_lines_of(run.values), content, now_utc()});
  std::vector<Params> equipment;
  for (std::size_t i = 0; i < run.equipment.size(); ++i) {
    const RunEquipment& item = run.equipment[i];
    equipment.push_back({run.bench_id, run.run_id, static_cast<std::int64_t>(i), item.instrument,
                         item.asset_number, item.identity, item.due_date,
                         std::int64_t{item.past_due ? 1 : 0}});
  }
  insert_rows(db,
              "INSERT INTO run_equipment (bench_id, run_id, position, instrument, asset_number, "
              "identity, due_date, past_due) VALUES",
              equipment);
  std::vector<Params> values;
  for (std::size_t i = 0; i < run.values.size(); ++i) {
    const CalibratedValue& value = run.values[i];
    values.push_back({run.bench_id, run.run_id, static_cast<std::int64_t>(i), value.model,
                      value.axis, value.quantity, value.value, sql::optional_real(value.u),
                      sql::optional_real(value.expanded_u), sql::optional_real(value.k),
                      sql::text_or_null(run.dut_serial)});
  }
  insert_rows(db,
              "INSERT INTO run_values (bench_id, run_id, position, model, axis, quantity, value, "
              "u, expanded_u, k, dut_serial) VALUES",
              values);
  return true;
}

std::vector<StoredRun> SqlRecordStore::runs_where(std::string_view condition,
                                                  const Params& params) const {
  sql::Connection& db = *connection_;
  std::vector<StoredRun> runs;
  std::unordered_map<std::string, std::size_t> index_of;
  db.each_row("SELECT " + text(kRunColumns) + " FROM runs r WHERE " + text(condition), params,
              [&](const Row& row) {
                runs.push_back(run_of(row));
                index_of.emplace(runs.back().bench_id + '\n' + runs.back().run_id, runs.size() - 1);
              });
  if (runs.empty()) return runs;
  // The rows of one run come together (ORDER BY its key): the run is looked up once per run.
  StoredRun* current = nullptr;
  const auto run_at = [&](const Row& row) -> StoredRun& {
    if (current == nullptr || current->bench_id != row.text_view(0) ||
        current->run_id != row.text_view(1)) {
      current = &runs[index_of.at(row.text(0) + '\n' + row.text(1))];
    }
    return *current;
  };
  db.each_row(
      "SELECT e.bench_id, e.run_id, e.instrument, e.asset_number, e.identity, e.due_date, "
      "e.past_due FROM run_equipment e JOIN runs r ON r.bench_id = e.bench_id AND r.run_id = "
      "e.run_id WHERE " +
          text(condition) + " ORDER BY e.bench_id, e.run_id, e.position",
      params, [&](const Row& row) {
        run_at(row).equipment.push_back(
            RunEquipment{row.text(2), row.text(3), row.text(4), row.text(5), row.integer(6) != 0});
      });
  return runs;
}

std::optional<StoredRun> SqlRecordStore::run(std::string_view bench_id,
                                             std::string_view run_id) const {
  const std::scoped_lock lock(mutex_);
  std::vector<StoredRun> found = sql::in_transaction(*connection_, Access::read, [&] {
    return runs_where("r.bench_id = $1 AND r.run_id = $2", {text(bench_id), text(run_id)});
  });
  if (found.empty()) return std::nullopt;
  return std::move(found.front());
}

std::vector<std::string> SqlRecordStore::run_ids(std::string_view bench_id) const {
  const std::scoped_lock lock(mutex_);
  const Rows rows = sql::in_transaction(*connection_, Access::read, [&] {
    return connection_->query("SELECT run_id FROM runs WHERE bench_id = $1", {text(bench_id)});
  });
  std::vector<std::string> ids;
  ids.reserve(rows.size());
  for (const Row& row : rows) ids.push_back(row.text(0));
  std::sort(ids.begin(), ids.end());
  return ids;
}

std::vector<StoredRun> SqlRecordStore::runs_of(std::string_view dut_serial) const {
  std::vector<StoredRun> runs;
  {
    const std::scoped_lock lock(mutex_);
    runs = sql::in_transaction(*connection_, Access::read,
                               [&] { return runs_where("r.dut_serial = $1", {text(dut_serial)}); });
  }
  std::sort(runs.begin(), runs.end(), [](const StoredRun& a, const StoredRun& b) {
    return std::tie(a.ended_utc, a.started_utc, a.bench_id, a.run_id) <
           std::tie(b.ended_utc, b.started_utc, b.bench_id, b.run_id);
  });
  return runs;
}

std::vector<RunHeadlines> SqlRecordStore::headlines_of(std::string_view dut_serial,
                                                       const std::vector<ValueName>& wanted) const {
  std::vector<RunHeadlines> runs;
  {
    const std::scoped_lock lock(mutex_);
    runs = sql::in_transaction(*connection_, Access::read, [&] {
      return headlines_where_dut(*connection_, text(dut_serial), wanted);
    });
  }
  std::sort(runs.begin(), runs.end(), [](const RunHeadlines& a, const RunHeadlines& b) {
    return std::tie(a.ended_utc, a.started_utc, a.bench_id, a.run_id) <
           std::tie(b.ended_utc, b.started_utc, b.bench_id, b.run_id);
  });
  return runs;
}

void SqlRecordStore::forget_runs(std::string_view bench_id) {
  const std::scoped_lock lock(mutex_);
  sql::in_transaction(*connection_, Access::write, [&] {
    const Params bench = {text(bench_id)};
    connection_->exec("DELETE FROM run_values WHERE bench_id = $1", bench);
    connection_->exec("DELETE FROM run_equipment WHERE bench_id = $1", bench);
    connection_->exec("DELETE FROM runs WHERE bench_id = $1", bench);
  });
}

Dut SqlRecordStore::add_dut(const Dut& dut) {
  check_dut(dut);
  Dut added = dut;
  added.registered_utc = now_utc();
  const std::scoped_lock lock(mutex_);
  sql::in_transaction(*connection_, Access::write, [&] {
    const Rows held =
        connection_->query("SELECT registered_utc FROM duts WHERE serial = $1", {dut.serial});
    if (!held.empty()) {
      throw StoreError(Kind::duplicate, "a DUT with serial '" + dut.serial +
                                            "' is in the store already (registered " +
                                            held.front().text(0) + ")");
    }
    connection_->exec(
        "INSERT INTO duts (" + text(kDutColumns) + ") VALUES ($1, $2, $3, $4, $5, $6, $7)",
        {added.serial, added.manufacturer, added.model, added.owner, added.customer, added.notes,
         added.registered_utc});
  });
  return added;
}

std::optional<Dut> SqlRecordStore::dut(std::string_view serial) const {
  const std::scoped_lock lock(mutex_);
  const Rows rows = sql::in_transaction(*connection_, Access::read, [&] {
    return connection_->query("SELECT " + text(kDutColumns) + " FROM duts WHERE serial = $1",
                              {text(serial)});
  });
  if (rows.empty()) return std::nullopt;
  return dut_of(rows.front());
}

std::vector<Dut> SqlRecordStore::duts() const {
  Rows rows;
  {
    const std::scoped_lock lock(mutex_);
    rows = sql::in_transaction(*connection_, Access::read, [&] {
      return connection_->query("SELECT " + text(kDutColumns) + " FROM duts");
    });
  }
  std::vector<Dut> found;
  found.reserve(rows.size());
  for (const Row& row : rows) found.push_back(dut_of(row));
  std::sort(found.begin(), found.end(),
            [](const Dut& a, const Dut& b) { return a.serial < b.serial; });
  return found;
}

void SqlRecordStore::put_asset(const Asset& asset) {
  check_asset(asset);
  const std::scoped_lock lock(mutex_);
  sql::in_transaction(*connection_, Access::write, [&] {
    connection_->exec(
        "INSERT INTO assets (" + text(kAssetColumns) +
            ") VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10) ON CONFLICT (asset_number) DO "
            "UPDATE SET kind = excluded.kind, manufacturer = excluded.manufacturer, model = "
            "excluded.model, serial = excluded.serial, certificate_number = "
            "excluded.certificate_number, issued_date = excluded.issued_date, due_date = "
            "excluded.due_date, stated_uncertainty = excluded.stated_uncertainty, notes = "
            "excluded.notes",
        {asset.asset_number, asset.kind, asset.manufacturer, asset.model, asset.serial,
         asset.certificate_number, asset.issued_date, asset.due_date,
         json_text(asset.stated_uncertainty), asset.notes});
  });
}

std::optional<Asset> SqlRecordStore::asset(std::string_view asset_number) const {
  const std::scoped_lock lock(mutex_);
  const Rows rows = sql::in_transaction(*connection_, Access::read, [&] {
    return connection_->query(
        "SELECT " + text(kAssetColumns) + " FROM assets WHERE asset_number = $1",
        {text(asset_number)});
  });
  if (rows.empty()) return std::nullopt;
  return asset_of(rows.front());
}

std::vector<Asset> SqlRecordStore::assets() const {
  Rows rows;
  {
    const std::scoped_lock lock(mutex_);
    rows = sql::in_transaction(*connection_, Access::read, [&] {
      return connection_->query("SELECT " + text(kAssetColumns) + " FROM assets");
    });
  }
  std::vector<Asset> found;
  found.reserve(rows.size());
  for (const Row& row : rows) found.push_back(asset_of(row));
  std::sort(found.begin(), found.end(),
            [](const Asset& a, const Asset& b) { return a.asset_number < b.asset_number; });
  return found;
}

Certificate SqlRecordStore::issue_certificate(std::string_view bench_id, std::string_view run_id,
                                              std::string_view signatory) {
  check_signatory(signatory);
  const std::scoped_lock lock(mutex_);
  return sql::in_transaction(*connection_, Access::write, [&] {
    sql::Connection& db = *connection_;
    const Params key = {text(bench_id), text(run_id)};
    const Rows runs =
        db.query("SELECT state, dut_serial FROM runs WHERE bench_id = $1 AND run_id = $2", key);
    if (runs.empty()) {
      throw StoreError(Kind::not_found, "no " + of_run(bench_id, run_id) + " in the store");
    }
    if (runs.front().text(0) != "completed") {
      throw StoreError(Kind::invalid, of_run(bench_id, run_id) + " ended '" + runs.front().text(0) +
                                          "': only a completed calibration gets a certificate");
    }
    const Rows held = db.query(
        "SELECT number FROM certificates WHERE bench_id = $1 AND run_id = $2 AND revision = 1",
        key);
    if (!held.empty()) {
      throw StoreError(Kind::duplicate, of_run(bench_id, run_id) + " has certificate " +
                                            held.front().text(0) +
                                            " already: re-issue it for a new revision");
    }
    Certificate issued;
    issued.issued_utc = now_utc();
    const std::string year = issued.issued_utc.substr(0, 4);
    // The lab-wide counter of the year, in this transaction: two benches issuing at once get
    // two numbers (one of them waits, or runs again after a serialization failure).
    const Rows counted = db.query(
        "INSERT INTO counters (name, value) VALUES ($1, 1) ON CONFLICT (name) DO UPDATE SET "
        "value = counters.value + 1 RETURNING value",
        {"certificate-" + year});
    issued.number = certificate_number(year, counted.front().integer(0));
    issued.revision = 1;
    issued.bench_id = text(bench_id);
    issued.run_id = text(run_id);
    issued.dut_serial = runs.front().text(1);
    issued.signatory = text(signatory);
    insert_certificate(db, issued);
    return issued;
  });
}

Certificate SqlRecordStore::reissue_certificate(std::string_view number, std::string_view signatory,
                                                std::string_view reason) {
  check_signatory(signatory);
  if (reason.find_first_not_of(' ') == std::string_view::npos) {
    throw StoreError(Kind::invalid, "a re-issue of certificate " + text(number) +
                                        " needs a reason (what changed)");
  }
  const std::scoped_lock lock(mutex_);
  return sql::in_transaction(*connection_, Access::write, [&] {
    const Rows latest = connection_->query("SELECT " + text(kCertificateColumns) +
                                               " FROM certificates WHERE number = $1 ORDER BY "
                                               "revision DESC LIMIT 1",
                                           {text(number)});
    if (latest.empty()) {
      throw StoreError(Kind::not_found, "no certificate " + text(number) + " in the store");
    }
    Certificate reissued = certificate_of(latest.front());
    reissued.revision += 1;
    reissued.signatory = text(signatory);
    reissued.reason = text(reason);
    reissued.issued_utc = now_utc();
    insert_certificate(*connection_, reissued);
    return reissued;
  });
}

std::vector<Certificate> SqlRecordStore::certificate(std::string_view number) const {
  const std::scoped_lock lock(mutex_);
  const Rows rows = sql::in_transaction(*connection_, Access::read, [&] {
    return connection_->query(
        "SELECT " + text(kCertificateColumns) + " FROM certificates WHERE number = $1",
        {text(number)});
  });
  return certificates_in(rows);
}

std::vector<Certificate> SqlRecordStore::certificates_of(std::string_view bench_id,
                                                         std::string_view run_id) const {
  const std::scoped_lock lock(mutex_);
  const Rows rows = sql::in_transaction(*connection_, Access::read, [&] {
    return connection_->query("SELECT " + text(kCertificateColumns) +
                                  " FROM certificates WHERE bench_id = $1 AND run_id = $2",
                              {text(bench_id), text(run_id)});
  });
  return certificates_in(rows);
}

}  // namespace calbench::store
