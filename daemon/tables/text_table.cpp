#include "text_table.hpp"

#include <algorithm>

namespace calbench::tables {

namespace {

// Characters on a terminal, counting each UTF-8 sequence once.
std::size_t width_of(const std::string& s) {
  return std::size_t(std::count_if(
      s.begin(), s.end(), [](char c) { return (static_cast<unsigned char>(c) & 0xC0) != 0x80; }));
}

}  // namespace

std::string text_table(const std::vector<std::string>& headings,
                       const std::vector<std::vector<std::string>>& rows) {
  std::vector<std::size_t> widths(headings.size(), 0);
  const auto measure = [&](const std::vector<std::string>& row) {
    for (std::size_t c = 0; c < row.size() && c < widths.size(); ++c)
      widths[c] = std::max(widths[c], width_of(row[c]));
  };
  measure(headings);
  for (const auto& row : rows) measure(row);
  std::size_t line_width = 0;
  for (const std::size_t w : widths) line_width += w + 2;
  std::string out;
  out.reserve((rows.size() + 1) * (line_width + 1));
  const auto line = [&](const std::vector<std::string>& row) {
    const std::size_t start = out.size();
    for (std::size_t c = 0; c < row.size() && c < widths.size(); ++c) {
      out += row[c];
      if (c + 1 < row.size()) out.append(widths[c] - width_of(row[c]) + 2, ' ');
    }
    while (out.size() > start && out.back() == ' ') out.pop_back();
    out += '\n';
  };
  line(headings);
  for (const auto& row : rows) line(row);
  return out;
}

std::string text_of(const nlohmann::json& j, const char* key) {
  if (!j.is_object()) return "";
  const auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : "";
}

}  // namespace calbench::tables
