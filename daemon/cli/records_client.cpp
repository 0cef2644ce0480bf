#include "records_client.hpp"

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

}  // namespace calbench::cli
