// The table of a DUT's history, what `calbench history SERIAL` prints and what calbenchd answers
// to GET /api/v1/duts/{serial}/history with Accept: text/plain (docs/http-api.md "A DUT's
// history"): made from the view below, which calbenchd builds from the store's values and
// calbench from the API's JSON; the same history gives the same text either way.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace calbench::tables {

// A calibrated value {"value", "u", "U", "k"}: each number absent where the member is absent or
// no number.
struct ValueNumbers {
  std::optional<double> value, u, expanded_u, k;
};

// One axis of a calibration's "values" that is an object.
struct ListedAxis {
  std::string name;
  bool has_members = false;                                  // an empty object lists no row
  std::vector<std::pair<std::string, ValueNumbers>> values;  // its members that are objects
  const ValueNumbers* value(std::string_view quantity) const;
};

// One element of the history's "calibrations" as the table reads it (an element that is no
// object is a calibration without anything).
struct ListedCalibration {
  std::string ended, run, bench;  // "" where absent or no string
  std::vector<ListedAxis> axes;   // the members of "values" that are objects
  const ListedAxis* axis(std::string_view name) const;
};

// A history as the table reads it: its calibrations (none unless "calibrations" is an array),
// and every other member of the history's JSON as a tree.
struct HistoryView {
  nlohmann::json rest;
  std::vector<ListedCalibration> calibrations;
};

// The view of a history's JSON tree.
HistoryView history_view(const nlohmann::json& history);

// The history as people read it: the DUT; one row per calibration and axis (date, run, bench,
// each headline value +/- U with k, rounded as GUM 7.2.6); the drift per year of each value
// +/- u (k = 1); the latest calibration's E_n against the previous and whether |E_n| <= 1; the
// DUT's runs that did not complete.
std::string history_table(const HistoryView& view);
std::string history_table(const nlohmann::json& history);

}  // namespace calbench::tables
