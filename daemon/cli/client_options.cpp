#include "client_options.hpp"

#include <CLI/CLI.hpp>
#include <cstdlib>
#include <fstream>

namespace calbench::cli {

void add_client_options(CLI::App& sub, ClientOptions& options) {
  sub.add_option("--server", options.server, "calbenchd URL (default http://127.0.0.1:8470)");
  sub.add_option("--token-file", options.token_file, "file holding the API token");
  sub.add_option("--data-dir", options.data_dir,
                 "the daemon's data directory, for its token (default /var/lib/calbench)");
}

std::string resolve_token(const ClientOptions& options) {
  if (const char* env = std::getenv("CALBENCH_TOKEN"); env && *env) return env;
  const std::string file =
      options.token_file.empty() ? options.data_dir + "/token" : options.token_file;
  std::ifstream in(file);
  std::string token;
  if (!in || !std::getline(in, token) || token.empty())
    throw std::runtime_error("no API token: set $CALBENCH_TOKEN, give --token-file, or make " +
                             file + " readable");
  while (!token.empty() && (token.back() == '\r' || token.back() == ' ')) token.pop_back();
  return token;
}

}  // namespace calbench::cli
