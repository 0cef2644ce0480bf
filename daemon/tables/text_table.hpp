// Text tables with aligned columns, what calbench prints and calbenchd answers as text/plain.
#pragma once

#include <nlohmann/json.hpp>
#include <string>
#include <vector>

namespace calbench::tables {

// Columns padded to their widest cell (a UTF-8 sequence counts once), two spaces apart, the last
// one unpadded; a line per row, the headings first.
std::string text_table(const std::vector<std::string>& headings,
                       const std::vector<std::vector<std::string>>& rows);

// A JSON string member, "" when `j` is no object, the member is absent or no string.
std::string text_of(const nlohmann::json& j, const char* key);

}  // namespace calbench::tables
