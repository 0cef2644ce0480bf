// A run's conditions (its journal's `conditions` records, summarised in ConditionsSummary) as
// JSON, for the record store and run.json's readers: the "conditions" object of
// docs/file-formats.md.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>

#include "calbench/records/records.hpp"

namespace calbench::records {

// {"instrument", "readings", "temperature_degc": {"min", "max", "mean"},
//  "relative_humidity_pct": {"min", "max", "mean"} or null, "first_time_s", "last_time_s"}
nlohmann::json to_json(const ConditionsSummary& conditions);

// The run's conditions from its journal (one streaming pass, the sweeps' calibrations passed
// over unparsed): the object above, or null when the journal has no conditions record (a run
// without an environment sensor, a journal of an older version). Throws JournalError for a
// journal that cannot be read.
nlohmann::json run_conditions_json(const std::filesystem::path& journal);
// The same as the summary itself.
std::optional<ConditionsSummary> run_conditions(const std::filesystem::path& journal);

}  // namespace calbench::records
