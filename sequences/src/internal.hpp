// Internal pieces of calbench_sequences; valijson stays inside schema_validation.cpp.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

#include "calbench/sequences/sequence.hpp"

namespace calbench::sequences::detail {

// One error as valijson gives it: the path as tokens ("[steps]", "[3]", ...; the "<root>" token
// dropped, the brackets kept off) and its description.
struct RawSchemaError {
  std::vector<std::string> path;
  std::string description;
};

const nlohmann::json& schema_document();  // the embedded schema, parsed once

// Every schema violation of `document`, in valijson's words.
std::vector<RawSchemaError> run_schema(const nlohmann::json& document);

// valijson's errors turned into pointers and reasons a user can act on: one error per unknown
// or missing field, the expected type or values spelled out, the summaries of parents dropped.
std::vector<ValidationError> explain_schema_errors(const std::vector<RawSchemaError>& raw,
                                                   const nlohmann::json& document,
                                                   std::string_view source);

// The value types from a document; adds the semantic errors (those need the bench) to
// `errors`, skipping fields that already have a schema error.
Sequence decode_sequence(const nlohmann::json& document, const instruments::BenchConfig& bench,
                         std::string_view source, std::vector<ValidationError>& errors);

std::string pointer_of(const std::vector<std::string>& tokens);  // escapes ~ and /
std::vector<std::string> tokens_of(std::string_view pointer);
// Orders pointers as the document reads: tokens compared one by one, array indices numerically.
bool pointer_less(std::string_view a, std::string_view b);

}  // namespace calbench::sequences::detail
