// Internal pieces of calbench_sequences.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "calbench/jsonio/schema.hpp"
#include "calbench/sequences/sequence.hpp"

namespace calbench::sequences::detail {

const jsonio::JsonSchema& sequence_schema();  // the embedded schema, compiled once

// The value types from a document; adds the semantic errors (those need the bench) to
// `errors`, skipping fields that already have a schema error.
Sequence decode_sequence(const nlohmann::json& document, const instruments::BenchConfig& bench,
                         std::string_view source, std::vector<ValidationError>& errors);

using jsonio::pointer_less;
using jsonio::pointer_of;
using jsonio::tokens_of;

}  // namespace calbench::sequences::detail
