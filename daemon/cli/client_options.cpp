#include "client_options.hpp"

#include <CLI/CLI.hpp>
#include <cstdlib>
#include <fstream>

namespace calbench::cli {

void add_client_options(CLI::App& sub, ClientOptions& options) {
  sub.add_option("--server", options.server,
                 std::string("calbenchd URL (default ") + default_server + ")")
      ->envname("CALBENCH_SERVER");
  sub.add_option("--token-file", options.token_file,
                 "file holding the API token (else $CALBENCH_TOKEN, else DIR/token)");
  sub.add_option("--data-dir", options.data_dir,
                 std::string("the daemon's data directory DIR, for its token (default ") +
                     default_data_dir + ")")
      ->envname("CALBENCH_DATA_DIR");
}

std::string resolve_token(const ClientOptions& options) {
  if (options.token_file.empty())
    if (const char* env = std::getenv("CALBENCH_TOKEN"); env && *env) return env;
  const std::string file =
      options.token_file.empty() ? options.data_dir + "/token" : options.token_file;
  std::ifstream in(file);
  const bool opened = bool(in);
  std::string token;
  if (!opened || !std::getline(in, token) || token.empty())
    throw std::runtime_error(
        "no API token: " + file + " is " + (opened ? "empty" : "not readable") +
        " (give --token-file, set $CALBENCH_TOKEN, or --data-dir / $CALBENCH_DATA_DIR for "
        "DIR/token)");
  while (!token.empty() && (token.back() == '\r' || token.back() == ' ')) token.pop_back();
  return token;
}

ApiClient connect_client(const ClientOptions& options) {
  std::string token;
  try {
    token = resolve_token(options);
  } catch (const std::runtime_error&) {
    // Without a daemon the token does not matter: say that first. Any HTTP answer (401 here)
    // is a daemon that answers; ConnectionError propagates.
    ApiClient(options.server, "").get("/api/v1/health");
    throw;
  }
  return ApiClient(options.server, token);
}

}  // namespace calbench::cli
