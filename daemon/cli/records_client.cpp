#include "records_client.hpp"

#include <algorithm>
#include <iostream>
#include <stdexcept>

#include "calbench/jsonio/parse.hpp"
#include "commands.hpp"

namespace calbench::cli {

using nlohmann::json;

json records_body(const HttpResponse& r) {
  json j = jsonio::parse_or_discarded(r.body);
  if (j.is_discarded()) return json{{"error", r.body}};
  return j;
}

void require_success(const std::string& what, const HttpResponse& r) {
  if (r.status / 100 == 2) return;
  const json j = records_body(r);
  const std::string message = j.is_object() && j.contains("error") && j["error"].is_string()
                                  ? j["error"].get<std::string>()
                                  : r.body;
  std::cerr << "calbench " << what << ": " << message << " (HTTP " << r.status << ")\n";
  throw RecordsRefused{r.status == 400 || r.status == 404 ? exit_bad_input : exit_failure};
}

int run_records_command(const std::string& what, const std::function<int()>& command) {
  try {
    return command();
  } catch (const RecordsRefused& refused) {
    return refused.exit_code;
  } catch (const ConnectionError& e) {
    std::cerr << "calbench " << what << ": " << e.what() << "\n";
    return exit_failure;
  } catch (const std::exception& e) {
    std::cerr << "calbench " << what << ": " << e.what() << "\n";
    return exit_bad_input;
  }
}

std::string path_escaped(const std::string& segment) {
  static constexpr char hex[] = "0123456789ABCDEF";
  std::string out;
  for (const char c : segment) {
    const auto u = static_cast<unsigned char>(c);
    if ((c >= 'A' && c <= 'Z') || (c >= 'a' && c <= 'z') || (c >= '0' && c <= '9') || c == '-' ||
        c == '.' || c == '_' || c == '~') {
      out.push_back(c);
    } else {
      out.push_back('%');
      out.push_back(hex[u >> 4]);
      out.push_back(hex[u & 15]);
    }
  }
  return out;
}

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

std::string text_of(const json& j, const char* key) {
  if (!j.is_object()) return "";
  const auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : "";
}

}  // namespace calbench::cli
