// Where the daemon is and how to authenticate: --server, $CALBENCH_TOKEN, --token-file, the
// data directory's token.
#pragma once

#include <string>

namespace CLI {
class App;
}

namespace calbench::cli {

struct ClientOptions {
  std::string server = "http://127.0.0.1:8470";
  std::string token_file;
  std::string data_dir = "/var/lib/calbench";
};

void add_client_options(CLI::App& sub, ClientOptions& options);
// Throws std::runtime_error saying where it looked.
std::string resolve_token(const ClientOptions& options);

}  // namespace calbench::cli
