// Where the daemon is and how to authenticate: --server / $CALBENCH_SERVER, --token-file /
// $CALBENCH_TOKEN, the token in --data-dir / $CALBENCH_DATA_DIR. A flag wins over the
// environment, the environment over the default.
#pragma once

#include <string>

#include "http_client.hpp"

namespace CLI {
class App;
}

namespace calbench::cli {

inline constexpr const char* default_server = "http://127.0.0.1:8470";
inline constexpr const char* default_data_dir = "/var/lib/calbench";

struct ClientOptions {
  std::string server = default_server;
  std::string token_file;
  std::string data_dir = default_data_dir;
};

void add_client_options(CLI::App& sub, ClientOptions& options);
// Throws std::runtime_error saying where it looked.
std::string resolve_token(const ClientOptions& options);
// A client for the daemon. A daemon that does not answer is reported as such (ConnectionError,
// exit 1) whatever the token; a missing or unreadable token only once the daemon answers
// (std::runtime_error, exit 2).
ApiClient connect_client(const ClientOptions& options);

}  // namespace calbench::cli
