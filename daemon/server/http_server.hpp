// The HTTP/JSON API of calbenchd (README "HTTP API"), on Boost.Beast. One thread per
// connection (a bench daemon has a handful of clients); none of them touches an instrument.
#pragma once

#include <cstdint>
#include <memory>
#include <string>

namespace calbench::daemon {

class Manager;
class EventBus;

struct HttpServerOptions {
  std::string address = "127.0.0.1";
  std::uint16_t port = 8470;  // 0: any free port
  std::string token;          // required on every request as "Authorization: Bearer <token>"
  std::size_t body_limit_bytes = 1 << 20;
  int max_connections = 32;
  std::string version;
};

class HttpServer {
 public:
  HttpServer(Manager& manager, EventBus& events, HttpServerOptions options);
  ~HttpServer();
  void start();  // binds and listens (throws std::system_error naming the address), then accepts
  void stop();
  std::uint16_t port() const;  // the bound port

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

}  // namespace calbench::daemon
