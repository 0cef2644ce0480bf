// A small blocking HTTP client for the calbenchd API (Boost.Beast behind a plain interface).
#pragma once

#include <functional>
#include <stdexcept>
#include <string>

namespace calbench::cli {

struct HttpResponse {
  int status = 0;
  std::string body;
  std::string content_type;
};

// The daemon could not be reached or broke the connection; the message names the URL.
class ConnectionError : public std::runtime_error {
 public:
  using std::runtime_error::runtime_error;
};

class ApiClient {
 public:
  ApiClient(std::string server_url, std::string token);
  HttpResponse get(const std::string& target) const;
  HttpResponse post(const std::string& target, const std::string& body) const;
  // Reads GET /api/v1/events, calling on_event(type, data) for each event until it returns
  // false. It starts from the oldest event the daemon still holds, so that a run that ended
  // before the stream opened is still seen to end (callers filter on the run id).
  void follow_events(
      const std::function<bool(const std::string&, const std::string&)>& on_event) const;
  const std::string& url() const { return url_; }

 private:
  HttpResponse request(const std::string& method, const std::string& target,
                       const std::string& body) const;
  std::string url_;
  std::string host_;
  std::string port_;
  std::string token_;
};

}  // namespace calbench::cli
