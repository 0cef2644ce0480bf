// without_secrets (location.hpp) on its own: the PostgreSQL module (postgres_module.hpp) needs
// it, and nothing else of the locations.
#include <algorithm>

#include "location.hpp"

namespace calbench::store {

std::string without_secrets(std::string message, const std::vector<std::string>& secrets) {
  std::vector<std::string> longest_first = secrets;
  std::sort(longest_first.begin(), longest_first.end(),
            [](const std::string& a, const std::string& b) { return a.size() > b.size(); });
  for (const std::string& secret : longest_first) {
    if (secret.empty()) continue;
    for (std::size_t at = message.find(secret); at != std::string::npos;
         at = message.find(secret, at + 3)) {
      message.replace(at, secret.size(), "***");
    }
  }
  return message;
}

}  // namespace calbench::store
