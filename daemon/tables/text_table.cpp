#include "text_table.hpp"

#include <algorithm>
#include <utility>

namespace calbench::tables {

namespace {

// Characters on a terminal, counting each UTF-8 sequence once.
std::size_t width_of(std::string_view s) {
  return std::size_t(std::count_if(
      s.begin(), s.end(), [](char c) { return (static_cast<unsigned char>(c) & 0xC0) != 0x80; }));
}

}  // namespace

TextTable::TextTable(std::vector<std::string> headings) : headings_(std::move(headings)) {
  widths_.reserve(headings_.size());
  for (const std::string& h : headings_) widths_.push_back(width_of(h));
}

void TextTable::reserve(std::size_t rows, std::size_t bytes_per_row) {
  const std::size_t columns = std::max<std::size_t>(headings_.size(), 1);
  cells_.reserve(rows * bytes_per_row);
  cell_ends_.reserve(rows * columns);
  cell_widths_.reserve(rows * columns);
  row_ends_.reserve(rows);
}

void TextTable::end_cell() {
  const std::size_t start = cell_ends_.empty() ? 0 : cell_ends_.back();
  const std::size_t width = width_of(std::string_view(cells_).substr(start));
  const std::size_t column =
      cell_ends_.size() - (row_ends_.empty() ? std::size_t{0} : row_ends_.back());
  if (column < widths_.size()) widths_[column] = std::max(widths_[column], width);
  cell_ends_.push_back(cells_.size());
  cell_widths_.push_back(width);
}

std::string TextTable::text() const {
  std::size_t line_width = 0;
  for (const std::size_t w : widths_) line_width += w + 2;
  std::string out;
  out.reserve((row_ends_.size() + 1) * (line_width + 1));
  // Each cell of a row but the last padded to its column's width and two spaces; the cells of
  // columns without a heading left out; no space at the line's end.
  const auto line = [&](std::size_t cells, auto&& text_of_cell, auto&& width_of_cell) {
    const std::size_t start = out.size();
    for (std::size_t c = 0; c < cells && c < widths_.size(); ++c) {
      out += text_of_cell(c);
      if (c + 1 < cells) out.append(widths_[c] - width_of_cell(c) + 2, ' ');
    }
    while (out.size() > start && out.back() == ' ') out.pop_back();
    out += '\n';
  };
  line(
      headings_.size(), [&](std::size_t c) -> std::string_view { return headings_[c]; },
      [&](std::size_t c) { return width_of(headings_[c]); });
  std::size_t first_cell = 0;
  for (const std::size_t row_end : row_ends_) {
    const auto text_of_cell = [&](std::size_t c) {
      const std::size_t i = first_cell + c;
      const std::size_t from = i == 0 ? 0 : cell_ends_[i - 1];
      return std::string_view(cells_).substr(from, cell_ends_[i] - from);
    };
    line(row_end - first_cell, text_of_cell,
         [&](std::size_t c) { return cell_widths_[first_cell + c]; });
    first_cell = row_end;
  }
  return out;
}

std::string text_table(const std::vector<std::string>& headings,
                       const std::vector<std::vector<std::string>>& rows) {
  TextTable table(headings);
  for (const auto& row : rows) {
    for (const std::string& cell : row) table.cell(cell);
    table.end_row();
  }
  return table.text();
}

std::string text_of(const nlohmann::json& j, const char* key) {
  if (!j.is_object()) return "";
  const auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : "";
}

}  // namespace calbench::tables
