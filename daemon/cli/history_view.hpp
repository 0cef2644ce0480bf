// The history of GET /api/v1/duts/{serial}/history as `calbench history` reads it: its
// calibrations' names and numbers, and its other members as a tree (docs/http-api.md "A DUT's
// history"). Read from the answer's text once, without a tree of its calibrations, or from a
// tree; the two views of one history are equal.
#pragma once

#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <utility>
#include <vector>

namespace calbench::cli {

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
// and every other member as a tree.
struct HistoryView {
  nlohmann::json rest;
  std::vector<ListedCalibration> calibrations;
};

// The view of a history's tree.
HistoryView history_view(const nlohmann::json& history);
// The view of the API's text, read once without a tree of its calibrations; nullopt for
// anything that jsonio::parse would refuse (not one JSON document, nested too deep, a number
// beyond a double).
std::optional<HistoryView> read_history_view(std::string_view text);

}  // namespace calbench::cli
