// Between schema.cpp (valijson) and schema_messages.cpp (words).
#pragma once

#include "calbench/jsonio/schema.hpp"

namespace calbench::jsonio::detail {

// One error as valijson gives it: the path as tokens (the "<root>" token dropped, the brackets
// of "[name]" and "[index]" taken off) and its description.
struct RawSchemaError {
  std::vector<std::string> path;
  std::string description;
};

std::vector<SchemaError> explain_schema_errors(const std::vector<RawSchemaError>& raw,
                                               const nlohmann::json& schema,
                                               const nlohmann::json& document);

}  // namespace calbench::jsonio::detail
