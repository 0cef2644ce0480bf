// JSON text handled as text: for documents carried as nlohmann's compact dump() (a calibration's
// text is several times smaller than its tree), the pretty form and the numbers without
// building the tree.
#pragma once

#include <functional>
#include <iosfwd>
#include <string>
#include <string_view>

namespace calbench::jsonio {

// Streams what nlohmann::json::parse(compact_json).dump(indent) gives, in one pass over the
// text: strings (with their escapes) and numbers are copied as they stand, which is what dump()
// writes again for text dump() made. Whitespace between tokens is skipped. Throws
// std::runtime_error, with the byte offset, for text that is not one JSON value (unbalanced,
// truncated, a bad token); what was streamed before the error stays streamed.
void write_indented(std::ostream& out, std::string_view compact_json, int indent = 2);

// Calls visit for every number of the document, in the order of the text, with its pointer:
// pointer + "/" + key for an object's member (the key unescaped, "~" and "/" as they are),
// pointer + "/" + index for an array's element; the document itself is "". A SAX walk: nothing
// is built but the pointer. Throws std::runtime_error for text that is not JSON.
void for_each_number(std::string_view json_text,
                     const std::function<void(const std::string& pointer, double value)>& visit);

}  // namespace calbench::jsonio
