// What the store checks of a value before it writes it, and a run's content as one canonical
// text: a replay of a run compares it instead of every row.
#pragma once

#include <string>

#include "calbench/store/record_store.hpp"

namespace calbench::store {

// Throw StoreError invalid naming the field and why.
void check_run(const StoredRun& run);
void check_dut(const Dut& dut);
void check_asset(const Asset& asset);
void check_signatory(std::string_view signatory);

// Every field of the run, as compact JSON with sorted keys: equal runs give equal texts.
std::string content_of(const StoredRun& run);

// A run's values packed one per line, "model TAB axis TAB quantity TAB value TAB u TAB U TAB k",
// an absent u, U or k empty, numbers in the shortest text that reads back as the same double:
// a history of a thousand runs is read as a thousand rows instead of one row per value. The
// names hold no control character (check_run), so the packing is unambiguous.
std::string value_lines_of(const std::vector<CalibratedValue>& values);
// Throws StoreError schema naming `what` when the text is not such lines.
std::vector<CalibratedValue> values_of_lines(std::string_view lines, const std::string& what);

// "CB-2026-000123": the year of issue and that year's counter, six digits or more.
std::string certificate_number(std::string_view year, std::int64_t count);

}  // namespace calbench::store
