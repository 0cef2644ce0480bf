// Text tables with aligned columns, what calbench prints and calbenchd answers as text/plain.
#pragma once

#include <cstddef>
#include <nlohmann/json.hpp>
#include <string>
#include <string_view>
#include <vector>

namespace calbench::tables {

// A table written cell by cell, row by row, its cells kept one after the other in one buffer
// (a history's table has thousands of rows), laid out as text_table lays its rows out.
class TextTable {
 public:
  explicit TextTable(std::vector<std::string> headings);
  // Room for `rows` rows of `bytes_per_row` bytes of cells, so that the cells are seldom copied
  // as they grow.
  void reserve(std::size_t rows, std::size_t bytes_per_row);
  // Appends to the cell being written; end_cell ends it, end_row the row.
  void append(std::string_view text) { cells_ += text; }
  void end_cell();
  void cell(std::string_view text) {
    append(text);
    end_cell();
  }
  void end_row() { row_ends_.push_back(cell_ends_.size()); }
  // The headings' line, then each row's.
  std::string text() const;

 private:
  std::vector<std::string> headings_;
  std::vector<std::size_t> widths_;     // each heading's column's widest cell
  std::string cells_;                   // every cell's text, one after the other
  std::vector<std::size_t> cell_ends_;  // where each cell ends in cells_
  std::vector<std::size_t> cell_widths_;
  std::vector<std::size_t> row_ends_;  // the count of cells up to each row's end
};

// Columns padded to their widest cell (a UTF-8 sequence counts once), two spaces apart, the last
// one unpadded; a line per row, the headings first.
std::string text_table(const std::vector<std::string>& headings,
                       const std::vector<std::vector<std::string>>& rows);

// A JSON string member, "" when `j` is no object, the member is absent or no string.
std::string text_of(const nlohmann::json& j, const char* key);

}  // namespace calbench::tables
