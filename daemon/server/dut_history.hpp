// The history of one device under test, as GET /api/v1/duts/{serial}/history answers it
// (docs/http-api.md "Devices under test"): every completed calibration with its headline values
// (the tumble model's bias and scale factor per axis, each with u, U and k), the change per year
// of each (a line weighted by 1/u^2, calibration/drift.hpp) and whether the latest calibration
// agrees with the previous one (E_n); as JSON, or as its table. Derived from the store's runs
// alone, no I/O.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

#include "calbench/store/record_store.hpp"

namespace calbench::daemon {

// The values a history follows: model, quantity (calibration.json's key), what people call it.
struct HeadlineQuantity {
  std::string_view model, quantity, label, unit;
};
inline constexpr HeadlineQuantity headline_quantities[] = {
    {"tumble", "bias_v", "bias", "V"},
    {"tumble", "scale_factor_v_per_g", "scale factor", "V/g"},
};

// Seconds since 1970 of an ISO 8601 UTC time "YYYY-MM-DDTHH:MM:SS[.fraction]Z" (the store's and
// the API's form); nullopt for anything else.
std::optional<double> unix_seconds_of(std::string_view iso_utc);

// The names of the headline quantities: what a history asks the store for (headlines_of).
std::vector<store::ValueName> headline_value_names();

// runs: store::RecordStore::headlines_of(dut.serial, headline_value_names()), oldest first (runs
// with more values do as well: the others are not looked at). A run that did not complete is
// listed under "other_runs" and is no calibration.
nlohmann::json dut_history_json(const store::Dut& dut,
                                const std::vector<store::RunHeadlines>& runs);
// The same history as compact JSON text, what the API answers: written directly, without a tree
// of its calibrations. Parsed, it equals dut_history_json(dut, runs), every number the same
// double (the shortest digits that read back as it).
std::string dut_history_text(const store::Dut& dut, const std::vector<store::RunHeadlines>& runs);

// The same history as the table `calbench history` prints (tables/history_table.hpp), made
// from the runs' values without JSON between: the text history_table gives for
// dut_history_text(dut, runs) read back (a number that is no finite double is absent, as there).
std::string dut_history_table(const store::Dut& dut, const std::vector<store::RunHeadlines>& runs);

// The JSON of a DUT as the API gives it (the store's registered_utc as "registered").
nlohmann::json dut_json(const store::Dut& dut);

}  // namespace calbench::daemon
