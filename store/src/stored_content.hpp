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

// "CB-2026-000123": the year of issue and that year's counter, six digits or more.
std::string certificate_number(std::string_view year, std::int64_t count);

}  // namespace calbench::store
