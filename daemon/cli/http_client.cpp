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

HttpResponse ApiClient::request(const std::string& method, const std::string& target,
                                const std::string& body) const {
  try {
    asio::io_context io;
    tcp::resolver resolver(io);
    tcp::socket socket(io);
    asio::connect(socket, resolver.resolve(host_, port_));
    http::request<http::string_body> req{http::string_to_verb(method), target, 11};
    req.set(http::field::host, host_);
    req.set(http::field::authorization, "Bearer " + token_);
    req.set(http::field::user_agent, "calbench");
    if (!body.empty()) req.set(http::field::content_type, "application/json");
    req.body() = body;
    req.keep_alive(false);
    req.prepare_payload();
    // A daemon may answer (413) before taking the whole body: read its answer all the same.
    beast::error_code write_error;
    http::write(socket, req, write_error);
    beast::flat_buffer buffer;
    http::response_parser<http::string_body> parser;
    parser.body_limit(256 * 1024 * 1024);
    http::read(socket, buffer, parser);
    auto res = parser.release();
    beast::error_code ec;
    socket.shutdown(tcp::socket::shutdown_both, ec);
    return {int(res.result_int()), res.body(), std::string(res[http::field::content_type])};
  } catch (const boost::system::system_error& e) {
    throw ConnectionError("cannot talk to calbenchd at " + url_ + ": " + e.code().message());
  }
}

HttpResponse ApiClient::get(const std::string& target) const { return request("GET", target, ""); }
HttpResponse ApiClient::post(const std::string& target, const std::string& body) const {
  return request("POST", target, body);
}

void ApiClient::follow_events(
    const std::function<bool(const std::string&, const std::string&)>& on_event) const {
  try {
    asio::io_context io;
    tcp::resolver resolver(io);
    tcp::socket socket(io);
    asio::connect(socket, resolver.resolve(host_, port_));
    http::request<http::empty_body> req{http::verb::get, "/api/v1/events", 11};
    req.set(http::field::host, host_);
    req.set(http::field::authorization, "Bearer " + token_);
    req.set(http::field::accept, "text/event-stream");
    req.set("Last-Event-ID", "0");
    http::write(socket, req);
    asio::streambuf buffer;
    asio::read_until(socket, buffer, "\r\n\r\n");
    std::istream in(&buffer);
    std::string status_line;
    std::getline(in, status_line);
    if (status_line.find(" 200") == std::string::npos)
      throw ConnectionError("calbenchd at " + url_ + " refused the event stream: " + status_line);
    for (std::string line; std::getline(in, line) && line != "\r";) {
    }
    std::string type, data;
    for (;;) {
      asio::read_until(socket, buffer, "\n");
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
  } catch (const boost::system::system_error& e) {
    throw ConnectionError("event stream from calbenchd at " + url_ +
                          " ended: " + e.code().message());
  }
}

}  // namespace calbench::cli
