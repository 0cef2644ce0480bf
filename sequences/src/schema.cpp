#include "internal.hpp"

namespace calbench::sequences::detail {

const jsonio::JsonSchema& sequence_schema() {
  static const jsonio::JsonSchema schema(sequence_schema_text());
  return schema;
}

}  // namespace calbench::sequences::detail
