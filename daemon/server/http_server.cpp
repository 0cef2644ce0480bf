#include "http_server.hpp"

#include <sys/socket.h>

#include <array>
#include <atomic>
#include <boost/asio/ip/tcp.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <list>
#include <mutex>
#include <nlohmann/json.hpp>
#include <regex>
#include <thread>

#include "../engine/event_bus.hpp"
#include "../engine/manager.hpp"

namespace calbench::daemon {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;
using nlohmann::json;

namespace {

using Request = http::request<http::string_body>;
using Response = http::response<http::string_body>;

Response reply(const Request& req, int status, const std::string& body, const std::string& type) {
  Response res{static_cast<http::status>(status), req.version()};
  res.set(http::field::server, "calbenchd");
  res.set(http::field::content_type, type);
  res.set(http::field::cache_control, "no-store");
  res.keep_alive(req.keep_alive());
  res.body() = body;
  res.prepare_payload();
  return res;
}

Response json_reply(const Request& req, int status, const json& body) {
  return reply(req, status, body.dump(2, ' ', false, json::error_handler_t::replace) + "\n",
               "application/json");
}

Response error_reply(const Request& req, int status, const std::string& message) {
  return json_reply(req, status, {{"error", message}, {"status", status}});
}

// Compares in time independent of where the strings differ.
bool same_secret(const std::string& a, const std::string& b) {
  unsigned char diff = a.size() == b.size() ? 0 : 1;
  for (std::size_t i = 0; i < a.size(); ++i)
    diff |= static_cast<unsigned char>(a[i] ^ b[i % (b.size() ? b.size() : 1)]);
  return diff == 0 && !b.empty();
}

}  // namespace

struct HttpServer::Impl {
  Manager& manager;
  EventBus& events;
  HttpServerOptions options;
  asio::io_context io;
  tcp::acceptor acceptor{io};
  std::thread accept_thread;
  std::mutex connections_mutex;
  std::list<std::pair<std::thread, std::shared_ptr<tcp::socket>>> connections;
  std::atomic<int> active{0};
  std::atomic<bool> stopping{false};

  Impl(Manager& m, EventBus& e, HttpServerOptions o)
      : manager(m), events(e), options(std::move(o)) {}

  Response route(const Request& req) {
    const auto auth = req[http::field::authorization];
    const std::string expected = "Bearer " + options.token;
    if (!same_secret(std::string(auth), expected))
      return error_reply(req, 401,
                         "missing or wrong token: send \"Authorization: Bearer <token>\"");

    std::string target(req.target());
    if (const auto q = target.find('?'); q != std::string::npos) target.resize(q);
    const bool get = req.method() == http::verb::get;
    const bool post = req.method() == http::verb::post;
    const auto result = [&](const ApiResult& r) { return json_reply(req, r.status, r.body); };
    static const std::regex run_path("^/api/v1/runs/([^/]+)(?:/([a-z.]+))?$");
    std::smatch m;

    if (target == "/api/v1/health") {
      if (!get) return error_reply(req, 405, "use GET");
      return json_reply(req, 200, {{"status", "ok"}, {"version", options.version}});
    }
    if (target == "/api/v1/bench") {
      if (!get) return error_reply(req, 405, "use GET");
      return result(manager.bench_status());
    }
    if (target == "/api/v1/runs") {
      if (post) return result(manager.submit(req.body()));
      if (get) return result(manager.list_runs());
      return error_reply(req, 405, "use GET or POST");
    }
    if (std::regex_match(target, m, run_path)) {
      const std::string id = m[1];
      const std::string what = m[2];
      if (!manager.valid_run_id(id)) return error_reply(req, 404, "no run " + id);
      if (what.empty()) {
        if (!get) return error_reply(req, 405, "use GET");
        return result(manager.run_status(id));
      }
      if (what == "pause" || what == "resume" || what == "abort" || what == "ack") {
        if (!post) return error_reply(req, 405, "use POST");
        return result(manager.control(id, what));
      }
      if (!get) return error_reply(req, 405, "use GET");
      if (what == "calibration") return result(manager.calibration(id));
      if (what == "readings.csv") {
        const auto csv = manager.run_file(id, "readings.csv");
        if (!csv) return error_reply(req, 404, "run " + id + " has no readings yet");
        return reply(req, 200, *csv, "text/csv");
      }
      if (what == "report") {
        const auto html = manager.run_file(id, "report.html");
        if (!html) return error_reply(req, 404, "run " + id + " has no report");
        return reply(req, 200, *html, "text/html; charset=utf-8");
      }
    }
    return error_reply(req, 404, "no such resource: " + target);
  }

  // Server-sent events until the client goes or the daemon stops.
  void stream_events(tcp::socket& socket, const Request& req) {
    http::response<http::empty_body> head{http::status::ok, req.version()};
    head.set(http::field::content_type, "text/event-stream");
    head.set(http::field::cache_control, "no-store");
    head.keep_alive(false);
    http::response_serializer<http::empty_body> sr{head};
    beast::error_code ec;
    http::write_header(socket, sr, ec);
    if (ec) return;
    std::uint64_t last = 0;
    if (const auto it = req.find("Last-Event-ID"); it != req.end())
      last = std::strtoull(std::string(it->value()).c_str(), nullptr, 10);
    else
      last = events.last_id();
    while (!stopping) {
      const auto batch = events.wait_after(last, std::chrono::seconds(15));
      std::string chunk;
      for (const Event& e : batch) {
        chunk += "id: " + std::to_string(e.id) + "\nevent: " + e.type +
                 "\ndata: " + e.data.dump(-1, ' ', false, json::error_handler_t::replace) + "\n\n";
        last = e.id;
      }
      if (batch.empty()) chunk = ": keep-alive\n\n";
      asio::write(socket, asio::buffer(chunk), ec);
      if (ec) return;
    }
  }

  void serve(std::shared_ptr<tcp::socket> socket) {
    beast::flat_buffer buffer;
    beast::error_code ec;
    // A client that stops talking must not hold a thread for ever.
    timeval timeout{30, 0};
    ::setsockopt(socket->native_handle(), SOL_SOCKET, SO_RCVTIMEO, &timeout, sizeof timeout);
    while (!stopping) {
      http::request_parser<http::string_body> parser;
      parser.body_limit(options.body_limit_bytes);
      parser.header_limit(16 * 1024);
      http::read_header(*socket, buffer, parser, ec);
      if (ec == http::error::end_of_stream || ec == asio::error::connection_reset) break;
      const bool too_large =
          !ec && parser.content_length() && *parser.content_length() > options.body_limit_bytes;
      if (!ec && !too_large) http::read(*socket, buffer, parser, ec);
      if (too_large || ec == http::error::body_limit) {
        Request req;
        req.version(11);
        auto res = error_reply(req, 413,
                               "request body over the limit of " +
                                   std::to_string(options.body_limit_bytes) + " bytes");
        res.keep_alive(false);
        http::write(*socket, res, ec);
        // Read and drop what the client is still sending (bounded), so that it sees the answer
        // instead of a reset connection.
        socket->shutdown(tcp::socket::shutdown_send, ec);
        timeval drain{2, 0};
        ::setsockopt(socket->native_handle(), SOL_SOCKET, SO_RCVTIMEO, &drain, sizeof drain);
        std::array<char, 65536> sink;
        std::size_t dropped = 0;
        while (dropped < 64 * options.body_limit_bytes) {
          const std::size_t n = socket->read_some(asio::buffer(sink), ec);
          if (ec) break;
          dropped += n;
        }
        break;
      }
      if (ec) {
        if (ec != asio::error::would_block && ec != asio::error::timed_out &&
            ec != asio::error::operation_aborted && ec != asio::error::eof) {
          Request req;
          req.version(11);
          auto res = error_reply(req, 400, "bad request: " + ec.message());
          res.keep_alive(false);
          http::write(*socket, res, ec);
        }
        break;
      }
      const Request req = parser.release();
      std::string target(req.target());
      if (target == "/api/v1/events" && req.method() == http::verb::get &&
          same_secret(std::string(req[http::field::authorization]), "Bearer " + options.token)) {
        stream_events(*socket, req);
        break;
      }
      Response res;
      try {
        res = route(req);
      } catch (const std::exception& e) {
        res = error_reply(req, 500, std::string("internal error: ") + e.what());
      }
      http::write(*socket, res, ec);
      if (ec || !res.keep_alive()) break;
    }
    socket->shutdown(tcp::socket::shutdown_both, ec);
  }

  void accept_loop() {
    while (!stopping) {
      auto socket = std::make_shared<tcp::socket>(io);
      beast::error_code ec;
      acceptor.accept(*socket, ec);
      if (stopping) break;
      if (ec) continue;
      std::lock_guard lock(connections_mutex);
      // Reap threads of connections that have ended.
      for (auto it = connections.begin(); it != connections.end();) {
        if (it->second.use_count() == 1 && it->first.joinable()) {
          it->first.join();
          it = connections.erase(it);
        } else {
          ++it;
        }
      }
      if (active >= options.max_connections) {
        Request req;
        req.version(11);
        auto res = error_reply(req, 503, "too many connections");
        res.keep_alive(false);
        http::write(*socket, res, ec);
        continue;
      }
      ++active;
      connections.emplace_back(std::thread([this, socket] {
                                 serve(socket);
                                 --active;
                               }),
                               socket);
    }
  }
};

HttpServer::HttpServer(Manager& manager, EventBus& events, HttpServerOptions options)
    : impl_(std::make_unique<Impl>(manager, events, std::move(options))) {}

HttpServer::~HttpServer() { stop(); }

void HttpServer::start() {
  const tcp::endpoint endpoint(asio::ip::make_address(impl_->options.address), impl_->options.port);
  impl_->acceptor.open(endpoint.protocol());
  impl_->acceptor.set_option(tcp::acceptor::reuse_address(true));
  beast::error_code ec;
  impl_->acceptor.bind(endpoint, ec);
  if (ec)
    throw std::system_error(ec, "cannot listen on " + impl_->options.address + ":" +
                                    std::to_string(impl_->options.port));
  impl_->acceptor.listen(asio::socket_base::max_listen_connections);
  impl_->accept_thread = std::thread([this] { impl_->accept_loop(); });
}

void HttpServer::stop() {
  if (!impl_ || impl_->stopping.exchange(true)) return;
  ::shutdown(impl_->acceptor.native_handle(), SHUT_RDWR);  // wakes the blocking accept
  if (impl_->accept_thread.joinable()) impl_->accept_thread.join();
  std::lock_guard lock(impl_->connections_mutex);
  for (auto& [thread, socket] : impl_->connections) ::shutdown(socket->native_handle(), SHUT_RDWR);
  for (auto& [thread, socket] : impl_->connections)
    if (thread.joinable()) thread.join();
  impl_->connections.clear();
}

std::uint16_t HttpServer::port() const { return impl_->acceptor.local_endpoint().port(); }

}  // namespace calbench::daemon
