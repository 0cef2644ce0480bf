// A small blocking HTTP client for the calbenchd API (Boost.Beast behind a plain interface).
#pragma once

#include <chrono>
#include <functional>
#include <stdexcept>
#include <string>
#include <string_view>

namespace calbench::cli {

struct HttpResponse {
  int status = 0;
  std::string body;
  std::string content_type;
  // Whether content_type's media type is `type` ("text/plain"), without regard to case, whatever
  // its parameters.
  bool is_media_type(std::string_view type) const;
};

// The daemon could not be reached, did not answer in time, or broke the connection; the message
// says "cannot reach calbenchd at URL: why". refused(): nothing listens at URL (the message then
// says how to start calbenchd or point the client at it).
class ConnectionError : public std::runtime_error {
 public:
  explicit ConnectionError(const std::string& what, bool refused = false)
      : std::runtime_error(what), refused_(refused) {}
  bool refused() const { return refused_; }

 private:
  bool refused_;
};

// The events to read: every event the daemon still holds (a run that ended before the stream
// opened is still seen to end; callers filter on the run id), or only those published after
// the stream opened (for following a run that is about to be resumed: its earlier end is old).
enum class EventsFrom { oldest, now };

class ApiClient {
 public:
  // Bounds on a daemon that does not answer: a connect that gets no SYN-ACK (a host that is
  // down), and a request or an event stream that goes silent (the daemon sends a keep-alive
  // comment every 15 s, so 45 s of silence on the stream is a daemon that hangs).
  static constexpr std::chrono::seconds connect_timeout{5};
  static constexpr std::chrono::seconds reply_timeout{60};
  static constexpr std::chrono::seconds event_silence_timeout{45};

  ApiClient(std::string server_url, std::string token);
  HttpResponse get(const std::string& target) const;
  // With an Accept header naming the media type wanted (the daemon may answer another).
  HttpResponse get(const std::string& target, const std::string& accept) const;
  HttpResponse post(const std::string& target, const std::string& body) const;
  HttpResponse put(const std::string& target, const std::string& body) const;
  // Reads GET /api/v1/events, calling on_event(type, data) for each event until it returns
  // false. on_open, if given, runs once the daemon has accepted the stream (with
  // EventsFrom::now every event published after that point is delivered).
  void follow_events(const std::function<bool(const std::string&, const std::string&)>& on_event,
                     EventsFrom from = EventsFrom::oldest,
                     const std::function<void()>& on_open = {}) const;
  const std::string& url() const { return url_; }

 private:
  HttpResponse request(const std::string& method, const std::string& target,
                       const std::string& body, const std::string& accept = "") const;
  std::string url_;
  std::string host_;
  std::string port_;
  std::string token_;
};

}  // namespace calbench::cli
