// A run as the record store keeps it (store::StoredRun), derived from its directory alone:
// run.json (the sequence and its DUT, the bench config and its assets, the instruments'
// identities, the equipment as checked at submission, the state and times) and calibration.json
// (every model's values with their uncertainties). The same directory gives an equal StoredRun
// however often it is read: recording it again changes nothing, and a store rebuilt from the
// run directories holds what the runs' sinks recorded.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "calbench/store/record_store.hpp"

namespace calbench::instruments {
struct BenchConfig;
}

namespace calbench::daemon {

// A run directory that cannot be made a StoredRun: what() names the file and why.
class StoredRunError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

// The bench's identity in the store: the bench config's `name`, or the machine's host name when
// the config has none (docs/file-formats.md "The bench config's identity").
std::string bench_id_of(std::string_view bench_name);
std::string bench_id_of(const instruments::BenchConfig& bench);

// Every calibrated value of a calibration.json document, model by model ("paper", "tumble" per
// axis; "matrix", "extended_matrix", "norm" for the whole sensor, a vector's elements by axis, a
// matrix's by row axis with the column's axis after a slash: "sensitivity_v_per_g/Y"). u is the
// budget's combined standard uncertainty where the model has a budget for the value, else the
// model's own (its fit's); U and k the budget's. Counts (positions, degrees of freedom), fit
// diagnostics and residuals are not values. In a fixed order: models, axes and keys sorted.
std::vector<store::CalibratedValue> calibrated_values(const nlohmann::json& calibration);

// The run in `dir` (run.json required; calibration.json when there is one). `fallback_bench_id`
// identifies the run's bench when its run.json's bench config has no name. A run still queued
// (never started) is no record of the store: `recordable` says so. Throws StoredRunError.
store::StoredRun stored_run_from_directory(const std::filesystem::path& dir,
                                           std::string_view fallback_bench_id);
// False for a run directory the store does not record: no run.json, or a run that never
// started (created, queued).
bool recordable_run_directory(const std::filesystem::path& dir);

// Lowercase hex SHA-256 of `bytes`.
std::string sha256_hex(std::string_view bytes);
// OpenSSL initialised for sha256_hex: its first digest loads OpenSSL's configuration and
// provider (some 2 MB of the library's pages, a millisecond). calbenchd calls it at start, so
// that no run's end pays it and the daemon's peak memory does not depend on whether a status
// read comes before or after the first stored run's digest.
void prepare_sha256();

}  // namespace calbench::daemon
