// `calbench history SERIAL`: a DUT's calibrations as a table, from the JSON of
// GET /api/v1/duts/{serial}/history (docs/http-api.md "Lab records").
#pragma once

#include <nlohmann/json.hpp>
#include <string>

#include "history_view.hpp"

namespace calbench::cli {

// The history as people read it: the DUT; one row per calibration and axis (date, run, bench,
// each headline value +/- U with k, rounded as GUM 7.2.6); the drift per year of each value
// +/- u (k = 1); the latest calibration's E_n against the previous and whether |E_n| <= 1; the
// DUT's runs that did not complete. The same text from the view of a history's text as from
// the view of its tree.
std::string history_table(const HistoryView& view);
std::string history_table(const nlohmann::json& history);

}  // namespace calbench::cli
