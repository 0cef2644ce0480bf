// The only file that includes valijson (its headers are slow to compile).
#include <algorithm>
#include <stdexcept>
#include <valijson/adapters/nlohmann_json_adapter.hpp>
#include <valijson/schema.hpp>
#include <valijson/schema_parser.hpp>
#include <valijson/validation_results.hpp>
#include <valijson/validator.hpp>

#include "schema_internal.hpp"

namespace calbench::jsonio {

// valijson::Schema is neither copyable nor movable: built in place, once; validation only reads
// it, so threads may share it.
struct JsonSchema::Impl {
  nlohmann::json document;
  valijson::Schema schema;
  explicit Impl(std::string_view text) : document(nlohmann::json::parse(text)) {
    valijson::SchemaParser parser(valijson::SchemaParser::kDraft7);
    const valijson::adapters::NlohmannJsonAdapter adapter(document);
    try {
      parser.populateSchema(adapter, schema);
    } catch (const std::exception& e) {
      throw std::invalid_argument(std::string("JSON Schema: ") + e.what());
    }
  }
};

JsonSchema::JsonSchema(std::string_view schema_text) : impl_(std::make_unique<Impl>(schema_text)) {}

JsonSchema::~JsonSchema() = default;

const nlohmann::json& JsonSchema::document() const { return impl_->document; }

std::vector<SchemaError> JsonSchema::validate(const nlohmann::json& document) const {
  valijson::Validator validator(valijson::Validator::kStrongTypes);
  valijson::ValidationResults results;
  const valijson::adapters::NlohmannJsonAdapter target(document);
  validator.validate(impl_->schema, target, &results);

  std::vector<detail::RawSchemaError> raw;
  valijson::ValidationResults::Error e;
  while (results.popError(e)) {
    detail::RawSchemaError r;
    for (const std::string& token : e.context) {
      if (token == "<root>") continue;
      // valijson writes every path token as "[name]" or "[index]".
      if (token.size() >= 2 && token.front() == '[' && token.back() == ']')
        r.path.push_back(token.substr(1, token.size() - 2));
      else
        r.path.push_back(token);
    }
    r.description = e.description;
    raw.push_back(std::move(r));
  }
  std::vector<SchemaError> errors = detail::explain_schema_errors(raw, impl_->document, document);
  std::stable_sort(errors.begin(), errors.end(), [](const SchemaError& a, const SchemaError& b) {
    return pointer_less(a.pointer, b.pointer);
  });
  return errors;
}

}  // namespace calbench::jsonio
