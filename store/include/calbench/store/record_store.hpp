#pragma once

// The lab's memory: devices under test, reference equipment, the runs and their calibrations,
// and numbered certificates, in one store shared by one bench (SQLite) or a lab of benches
// (PostgreSQL). The journals stay the source of truth: everything about a run here is derived
// from its directory, so that recording a run again changes nothing and a store rebuilt from
// the run directories holds the same content. DUTs, assets and certificates are the store's
// own (they are not in any journal) and survive a rebuild of the runs.
//
// Contract of every backend (one test suite runs against both):
// - every call is one transaction: it is done whole or not at all;
// - a StoreError names what is wrong (which DUT, which asset, which run, which field) and never
//   carries a password or a connection string's secret parts;
// - calls may come from several threads and several processes (several benches on one
//   PostgreSQL) at once.

#include <cstdint>
#include <memory>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

namespace calbench::store {

// Default visibility: thrown inside the store's PostgreSQL module (built with hidden symbols) and
// caught by the program, one type on both sides.
class __attribute__((visibility("default"))) StoreError : public std::runtime_error {
 public:
  enum class Kind {
    bad_location,  // the store URL or path cannot be used (which part, why)
    unreachable,   // the database does not answer (a bench goes on; records catch up later)
    refused,       // the database answered and refused us (authentication, permissions)
    duplicate,     // the thing exists already (a DUT's serial, an asset's number)
    not_found,     // an unknown DUT, asset, run or certificate
    invalid,       // a value that cannot be stored (which field, why)
    schema,        // the database's schema is newer than this program, or broken
  };
  StoreError(Kind kind, const std::string& message) : std::runtime_error(message), kind_(kind) {}
  Kind kind() const { return kind_; }

 private:
  Kind kind_;
};

// A device under test. The serial is unique across the lab.
struct Dut {
  std::string serial;
  std::string manufacturer, model, owner, customer, notes;
  std::string registered_utc;  // ISO 8601, set by the store when added
  bool operator==(const Dut&) const = default;
};

// One piece of reference equipment (a meter, a stage, an environment sensor) and its own
// calibration certificate. Dates are ISO 8601 calendar dates (YYYY-MM-DD).
struct Asset {
  std::string asset_number;  // unique across the lab
  std::string kind;          // "meter", "stage" or "environment"
  std::string manufacturer, model, serial;
  std::string certificate_number, issued_date, due_date;
  // The certificate's stated uncertainty, where the budget should use it instead of the data
  // sheet: {"source": "...", "terms": {...}} as docs/file-formats.md describes; null when none.
  nlohmann::json stated_uncertainty;
  std::string notes;
  bool operator==(const Asset&) const = default;
};

// Which asset a bench instrument of a run was, and whether it was still in calibration.
struct RunEquipment {
  std::string instrument;    // the bench config's name ("dmm-x", "sweep")
  std::string asset_number;  // "" when the bench config ties it to no asset
  std::string identity;      // what it answered when opened (*IDN?), "" when unknown
  std::string due_date;      // the asset's due date on the day of the run
  bool past_due = false;     // due before the run started (only with the run's override)
  bool operator==(const RunEquipment&) const = default;
};

// One calibrated value: a model's quantity of one axis, with its uncertainty where the model
// states one (u standard, U expanded with coverage factor k).
struct CalibratedValue {
  std::string model;     // "paper", "tumble", "matrix", "extended_matrix", "norm"
  std::string axis;      // "X", "Y", "Z", or "" for a value of the whole sensor
  std::string quantity;  // the calibration.json key, units in the name ("bias_v")
  double value = 0;
  std::optional<double> u, expanded_u, k;
  bool operator==(const CalibratedValue&) const = default;
};

// A run as the store keeps it, derived from its directory (run.json, calibration.json, the
// journal). (bench_id, run_id) is the key across the lab.
struct StoredRun {
  std::string bench_id;  // the bench config's name
  std::string run_id;
  std::string dut_serial;  // "" when the sequence names none
  std::string state;       // run.json's final state
  std::string sequence_name;
  std::string started_utc, ended_utc;
  std::vector<RunEquipment> equipment;
  bool equipment_override = false;  // the run was allowed with equipment past its due date
  std::vector<CalibratedValue> values;
  nlohmann::json conditions;       // the measured conditions (environment sensor), or null
  std::string calibration_sha256;  // of calibration.json as written, "" without one
  bool operator==(const StoredRun&) const = default;
};

// A model's quantity, as CalibratedValue names it ({"tumble", "bias_v"}).
struct ValueName {
  std::string model, quantity;
  bool operator==(const ValueName&) const = default;
};

// A run of one DUT with only the values asked for: what a history shows of each calibration.
struct RunHeadlines {
  std::string bench_id, run_id, state, sequence_name, started_utc, ended_utc;
  bool equipment_override = false;
  std::vector<CalibratedValue> values;  // the asked-for values of every axis, in the run's order
  bool operator==(const RunHeadlines&) const = default;
};

// A certificate issued for a completed calibration. The number is unique across the lab and
// allocated inside the store's transaction (never from a counter in a file); a re-issue keeps
// the number, takes the next revision and keeps every earlier revision.
struct Certificate {
  std::string number;
  int revision = 1;
  std::string bench_id, run_id, dut_serial;
  std::string signatory, issued_utc;
  std::string reason;  // why it was re-issued ("" for revision 1)
  bool operator==(const Certificate&) const = default;
};

class RecordStore {
 public:
  virtual ~RecordStore() = default;

  // Where the store is, for logs and errors, without any secret.
  virtual std::string location() const = 0;

  // Records a run: true when it was new or its content changed, false when the store held it
  // already as it is (a replay). A run naming an unknown DUT is refused (not_found).
  virtual bool record_run(const StoredRun& run) = 0;
  virtual std::optional<StoredRun> run(std::string_view bench_id,
                                       std::string_view run_id) const = 0;
  // The runs of one bench (the keys only: for reconciling with the run directories).
  virtual std::vector<std::string> run_ids(std::string_view bench_id) const = 0;
  // Every run of one DUT, oldest first by ended_utc.
  virtual std::vector<StoredRun> runs_of(std::string_view dut_serial) const = 0;
  // Every run of one DUT, in runs_of's order, with only the values whose model and quantity are
  // in `wanted` (none when it is empty): a history of a thousand calibrations reads the few
  // values it shows, not every model's. This default filters runs_of; a backend that can ask
  // its database for the values alone overrides it.
  virtual std::vector<RunHeadlines> headlines_of(std::string_view dut_serial,
                                                 const std::vector<ValueName>& wanted) const;
  // Removes every run of one bench (and nothing else): the first step of a rebuild.
  virtual void forget_runs(std::string_view bench_id) = 0;

  virtual Dut add_dut(const Dut& dut) = 0;  // duplicate serial: StoreError duplicate
  virtual std::optional<Dut> dut(std::string_view serial) const = 0;
  virtual std::vector<Dut> duts() const = 0;  // by serial

  virtual void put_asset(const Asset& asset) = 0;  // adds or replaces by asset_number
  virtual std::optional<Asset> asset(std::string_view asset_number) const = 0;
  virtual std::vector<Asset> assets() const = 0;  // by asset_number

  // Issues revision 1 of a new certificate for a completed run of the store.
  virtual Certificate issue_certificate(std::string_view bench_id, std::string_view run_id,
                                        std::string_view signatory) = 0;
  // Issues the next revision of an existing certificate.
  virtual Certificate reissue_certificate(std::string_view number, std::string_view signatory,
                                          std::string_view reason) = 0;
  // Every revision of one certificate, oldest first; empty when unknown.
  virtual std::vector<Certificate> certificate(std::string_view number) const = 0;
  // The certificates of one run, every revision, oldest first.
  virtual std::vector<Certificate> certificates_of(std::string_view bench_id,
                                                   std::string_view run_id) const = 0;
};

// One run as headlines_of gives it: its values whose model and quantity are in `wanted`.
RunHeadlines headlines_of_run(const StoredRun& run, const std::vector<ValueName>& wanted);

// Opens (and creates or migrates) the store at a location:
// - a path, or "sqlite:PATH": SQLite in WAL mode (the default: DIR/records.sqlite);
// - "postgresql://..." or "postgres://...": a libpq URI; "postgresql:service=NAME" or any
//   libpq key=value string after "postgresql:". Passwords come from libpq's own mechanisms
//   (PGPASSFILE / ~/.pgpass with mode 0600, or a service file), never from logs or errors.
std::unique_ptr<RecordStore> open_record_store(std::string_view location);

}  // namespace calbench::store
