#include "http_client.hpp"

#include <boost/asio/connect.hpp>
#include <boost/asio/ip/tcp.hpp>
#include <boost/asio/read_until.hpp>
#include <boost/asio/streambuf.hpp>
#include <boost/beast/core.hpp>
#include <boost/beast/http.hpp>
#include <istream>

namespace calbench::cli {

namespace asio = boost::asio;
namespace beast = boost::beast;
namespace http = beast::http;
using tcp = asio::ip::tcp;

namespace {

// Runs one asynchronous operation to its end on `io` (nothing else runs there): the blocking
// interface, with beast::tcp_stream's timeouts, which blocking socket calls do not have.
template <class Start>
beast::error_code run_one(asio::io_context& io, Start&& start) {
  beast::error_code result = asio::error::would_block;
  start([&result](const beast::error_code& ec, auto&&...) { result = ec; });
  io.restart();
  io.run();
  return result;
}

std::string why(const beast::error_code& ec, std::chrono::seconds timeout) {
  if (ec == beast::error::timeout)
    return "no answer within " + std::to_string(timeout.count()) + " s";
  return ec.message();
}

}  // namespace

ApiClient::ApiClient(std::string server_url, std::string token)
    : url_(std::move(server_url)), token_(std::move(token)) {
  std::string rest = url_;
  if (rest.rfind("http://", 0) != 0)
    throw std::invalid_argument("--server " + url_ + ": only http://HOST:PORT is supported");
  rest = rest.substr(7);
  if (const auto slash = rest.find('/'); slash != std::string::npos) rest.resize(slash);
  const auto colon = rest.rfind(':');
  host_ = colon == std::string::npos ? rest : rest.substr(0, colon);
  port_ = colon == std::string::npos ? "80" : rest.substr(colon + 1);
  if (host_.size() > 2 && host_.front() == '[') host_ = host_.substr(1, host_.size() - 2);
}

namespace {

void connect(asio::io_context& io, beast::tcp_stream& stream, const std::string& host,
             const std::string& port, const std::string& url) {
  tcp::resolver resolver(io);
  beast::error_code ec;
  const auto endpoints = resolver.resolve(host, port, ec);
  if (ec) throw ConnectionError("cannot reach calbenchd at " + url + ": " + ec.message());
  stream.expires_after(ApiClient::connect_timeout);
  ec = run_one(io, [&](auto handler) { stream.async_connect(endpoints, handler); });
  if (ec == asio::error::connection_refused)
    throw ConnectionError("cannot reach calbenchd at " + url + ": " + ec.message() +
                              ": no calbenchd listens there. Start it (systemctl start calbenchd, "
                              "or calbenchd --config BENCH.json --data-dir DIR), or give its "
                              "address with --server URL or $CALBENCH_SERVER",
                          true);
  if (ec)
    throw ConnectionError("cannot reach calbenchd at " + url + ": " +
                          why(ec, ApiClient::connect_timeout));
}

}  // namespace

HttpResponse ApiClient::request(const std::string& method, const std::string& target,
                                const std::string& body, const std::string& accept) const {
  asio::io_context io;
  beast::tcp_stream stream(io);
  connect(io, stream, host_, port_, url_);
  http::request<http::string_body> req{http::string_to_verb(method), target, 11};
  req.set(http::field::host, host_);
  req.set(http::field::authorization, "Bearer " + token_);
  req.set(http::field::user_agent, "calbench");
  if (!accept.empty()) req.set(http::field::accept, accept);
  if (!body.empty()) req.set(http::field::content_type, "application/json");
  req.body() = body;
  req.keep_alive(false);
  req.prepare_payload();
  stream.expires_after(reply_timeout);
  // A daemon may answer (413) before taking the whole body: read its answer all the same.
  run_one(io, [&](auto handler) { http::async_write(stream, req, handler); });
  // Beast reads as much as the buffer has room for, at least 512 bytes: with room for 64 KiB a
  // large answer (a history's table) takes a few reads rather than one per 512 bytes.
  beast::flat_buffer buffer;
  buffer.reserve(64 * 1024);
  http::response_parser<http::string_body> parser;
  parser.body_limit(256 * 1024 * 1024);
  const beast::error_code ec =
      run_one(io, [&](auto handler) { http::async_read(stream, buffer, parser, handler); });
  if (ec)
    throw ConnectionError(
        "cannot reach calbenchd at " + url_ + ": " +
        (ec == http::error::end_of_stream ? std::string("no reply") : why(ec, reply_timeout)));
  auto res = parser.release();
  beast::error_code ignored;
  stream.socket().shutdown(tcp::socket::shutdown_both, ignored);
  std::string content_type(res[http::field::content_type]);
  return {int(res.result_int()), std::move(res.body()), std::move(content_type)};
}

bool HttpResponse::is_media_type(std::string_view type) const {
  std::string_view media = std::string_view(content_type).substr(0, content_type.find(';'));
  while (!media.empty() && (media.back() == ' ' || media.back() == '\t')) media.remove_suffix(1);
  return beast::iequals(beast::string_view(media.data(), media.size()),
                        beast::string_view(type.data(), type.size()));
}

HttpResponse ApiClient::get(const std::string& target) const { return request("GET", target, ""); }
HttpResponse ApiClient::get(const std::string& target, const std::string& accept) const {
  return request("GET", target, "", accept);
}
HttpResponse ApiClient::post(const std::string& target, const std::string& body) const {
  return request("POST", target, body);
}
HttpResponse ApiClient::put(const std::string& target, const std::string& body) const {
  return request("PUT", target, body);
}

void ApiClient::follow_events(
    const std::function<bool(const std::string&, const std::string&)>& on_event, EventsFrom from,
    const std::function<void()>& on_open) const {
  asio::io_context io;
  beast::tcp_stream stream(io);
  connect(io, stream, host_, port_, url_);
  http::request<http::empty_body> req{http::verb::get, "/api/v1/events", 11};
  req.set(http::field::host, host_);
  req.set(http::field::authorization, "Bearer " + token_);
  req.set(http::field::accept, "text/event-stream");
  if (from == EventsFrom::oldest) req.set("Last-Event-ID", "0");
  asio::streambuf buffer;
  std::istream in(&buffer);
  const auto fail = [&](const beast::error_code& ec) {
    throw ConnectionError("the event stream from calbenchd at " + url_ +
                          " ended: " + why(ec, event_silence_timeout));
  };
  stream.expires_after(reply_timeout);
  if (auto ec = run_one(io, [&](auto handler) { http::async_write(stream, req, handler); }))
    fail(ec);
  if (auto ec = run_one(
          io, [&](auto handler) { asio::async_read_until(stream, buffer, "\r\n\r\n", handler); }))
    fail(ec);
  std::string status_line;
  std::getline(in, status_line);
  if (status_line.find(" 200") == std::string::npos)
    throw ConnectionError("calbenchd at " + url_ + " refused the event stream: " + status_line);
  for (std::string line; std::getline(in, line) && line != "\r";) {
  }
  if (on_open) on_open();
  std::string type, data;
  for (;;) {
    stream.expires_after(event_silence_timeout);
    if (auto ec = run_one(
            io, [&](auto handler) { asio::async_read_until(stream, buffer, "\n", handler); }))
      fail(ec);
    std::string line;
    std::getline(in, line);
    if (!line.empty() && line.back() == '\r') line.pop_back();
    if (line.empty()) {
      if (!type.empty() && !on_event(type, data)) return;
      type.clear();
      data.clear();
    } else if (line.rfind("event: ", 0) == 0) {
      type = line.substr(7);
    } else if (line.rfind("data: ", 0) == 0) {
      data += line.substr(6);
    }
  }
}

}  // namespace calbench::cli
