// JSON from outside the process (files, request bodies, journal lines, replies), parsed with
// limits: nesting deeper than max_depth is refused, and so is a number beyond the range of a
// double (nlohmann reports that one as out_of_range, which callers that catch parse_error let
// escape). The document is built by nlohmann's own SAX DOM builder behind a SAX handler that
// counts the depth, so a hostile document never reaches a recursive serializer or validator.
//
// Every refusal is a JsonInputError, which is a nlohmann::json::parse_error: code that catches
// parse_error keeps working, and gets the line, column and JSON Pointer besides.
#pragma once

#include <cstddef>
#include <iosfwd>
#include <nlohmann/json.hpp>
#include <span>
#include <string>
#include <string_view>
#include <vector>

namespace calbench::jsonio {

// Far deeper than any calbench format needs (run.json, the deepest, nests 7 levels).
inline constexpr int max_depth = 64;

class JsonInputError : public nlohmann::json::parse_error {
 public:
  JsonInputError(const nlohmann::json::parse_error& base, std::size_t line, std::size_t column,
                 std::string reason, std::string pointer);
  std::size_t line() const { return line_; }      // 1-based
  std::size_t column() const { return column_; }  // 1-based, in bytes
  // What is wrong, without nlohmann's prefix: "syntax error while parsing value - ...",
  // "nesting deeper than 64 levels", "number overflow parsing '1e400'".
  const std::string& reason() const { return reason_; }
  // JSON Pointer of the value being read when the parser stopped ("" at the top). Exact for a
  // number overflow and for nesting; for a syntax error, the last member or element reached.
  const std::string& pointer() const { return pointer_; }
  // "LINE:COLUMN: reason", to put after a file name.
  std::string located() const;
  bool too_deep() const { return id == depth_error_id; }
  bool number_overflow() const { return id == overflow_error_id; }

  static constexpr int depth_error_id = 190;
  static constexpr int overflow_error_id = 191;

 private:
  std::size_t line_, column_;
  std::string reason_, pointer_;
};

// Throw JsonInputError for anything that is not one JSON document within the limits.
nlohmann::json parse(std::string_view text);
nlohmann::json parse(std::istream& in);  // reads the stream to its end first
nlohmann::ordered_json parse_ordered(std::string_view text);
// parse's limits and errors, with every member named `key`, at any depth, left out: never built
// (a calibration's per-position "residuals", which a reader of its values does not need).
nlohmann::json parse_without_member(std::string_view text, std::string_view key);
// parse's limits and errors, keeping of every object only the members `kept` lists for its depth:
// kept[0] for the document's own members, kept[1] for theirs, and so on (an array counts as a
// level, as an object does). An empty list, or a depth past the lists, keeps every member. What
// is left out is never built: a few of a calibration's values without the tree of its budgets.
nlohmann::json parse_members(std::string_view text,
                             std::span<const std::vector<std::string_view>> kept);

// Never throw for bad input: a discarded value (is_discarded()) instead, like
// nlohmann::json::parse(text, nullptr, false); `error`, when given, receives located().
nlohmann::json parse_or_discarded(std::string_view text, std::string* error = nullptr);

}  // namespace calbench::jsonio
