// The calibration result as JSON, schema "calbench.calibration/1" (docs/file-formats.md
// "Calibration JSON").
#pragma once

#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string>
#include <string_view>

#include "calbench/calibration/calibrate.hpp"

namespace calbench::calibration {

inline constexpr const char* calibration_schema = "calbench.calibration/1";

nlohmann::json to_json(const CalibrationResult& result);
// to_json with each tumble's "residuals" null: the tree of what a reader of the models' values
// and budgets needs, without the per-position entries that are most of a long run's tree.
nlohmann::json to_json_without_residuals(const CalibrationResult& result);

// What `j = to_json(result)`, then `j[key] = value` for each of top_level_members, then
// `j.dump()` gives, byte for byte, without building the per-position residual entries of the
// tumbles as a tree (they are most of the tree's size): they are written as text one number at
// a time instead.
std::string to_json_text(const CalibrationResult& result,
                         const nlohmann::json& top_level_members = nlohmann::json::object());

// The "term" of a second-order term in the JSON: "f_x^2", "f_x f_y", ...
std::string second_order_term_name(const SecondOrderTerm& term);

// A calibration JSON that cannot be read: what() names the JSON pointer of the member at fault
// ("calibration JSON: /axes/X/tumble/bias_g is not a number"), pointer() gives it alone.
class CalibrationJsonError : public std::runtime_error {
 public:
  CalibrationJsonError(std::string pointer, const std::string& problem);
  const std::string& pointer() const { return pointer_; }

 private:
  std::string pointer_;
};

// Reads back everything to_json and to_json_text write: for every document j they make,
// to_json(calibration_from_json(j)) == j (a NaN, which JSON writes as null, reads as NaN, or as
// absent where the member is optional). Members a document of an older writer lacks read as
// their defaults; the quantities apply needs (the paper's constants, the tumble's K1, K0 and
// K1 K0, the matrix offsets and sensitivities, the norm's bias, scale and misalignments) must be
// numbers. Throws CalibrationJsonError naming the pointer of a member that is missing or of the
// wrong type, and of a schema other than calibration_schema. Top-level members the result does
// not hold (beside "partial", "positions_used" and "positions_planned") are not read.
CalibrationResult calibration_from_json(const nlohmann::json& document);

// The same from the document's text (what to_json_text or dump() makes), without a tree of the
// tumbles' per-position residuals: each entry is read into the result as it is parsed. Throws
// CalibrationJsonError for text that is not JSON (the pointer is then "", the byte offset in
// what()) or nested deeper than 64 levels, and as calibration_from_json.
CalibrationResult calibration_from_json_text(std::string_view text);

}  // namespace calbench::calibration
