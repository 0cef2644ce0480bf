// The only file that includes valijson (its headers are slow to compile).
#include <valijson/adapters/nlohmann_json_adapter.hpp>
#include <valijson/schema.hpp>
#include <valijson/schema_parser.hpp>
#include <valijson/validation_results.hpp>
#include <valijson/validator.hpp>

#include "internal.hpp"

namespace calbench::sequences::detail {

const nlohmann::json& schema_document() {
  static const nlohmann::json document = nlohmann::json::parse(sequence_schema_text());
  return document;
}

namespace {

// Built once, in place (valijson::Schema is not copyable); validation only reads it, so
// threads may share it.
struct CompiledSchema {
  valijson::Schema schema;
  CompiledSchema() {
    valijson::SchemaParser parser(valijson::SchemaParser::kDraft7);
    const valijson::adapters::NlohmannJsonAdapter adapter(schema_document());
    parser.populateSchema(adapter, schema);
  }
};

const valijson::Schema& compiled_schema() {
  static const CompiledSchema compiled;
  return compiled.schema;
}

}  // namespace

std::vector<RawSchemaError> run_schema(const nlohmann::json& document) {
  valijson::Validator validator(valijson::Validator::kStrongTypes);
  valijson::ValidationResults results;
  const valijson::adapters::NlohmannJsonAdapter target(document);
  validator.validate(compiled_schema(), target, &results);

  std::vector<RawSchemaError> errors;
  valijson::ValidationResults::Error e;
  while (results.popError(e)) {
    RawSchemaError raw;
    for (const std::string& token : e.context) {
      if (token == "<root>") continue;
      // valijson writes every path token as "[name]" or "[index]".
      if (token.size() >= 2 && token.front() == '[' && token.back() == ']')
        raw.path.push_back(token.substr(1, token.size() - 2));
      else
        raw.path.push_back(token);
    }
    raw.description = e.description;
    errors.push_back(std::move(raw));
  }
  return errors;
}

}  // namespace calbench::sequences::detail
