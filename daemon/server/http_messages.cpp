#include "http_messages.hpp"

#include <algorithm>
#include <charconv>
#include <optional>
#include <sstream>

#include "web_session.hpp"

namespace calbench::daemon {

namespace http = boost::beast::http;
using nlohmann::json;

namespace {

constexpr std::size_t max_path_segments = 8;
constexpr std::size_t max_segment_bytes = 256;
constexpr std::size_t max_run_id_bytes = 64;

}  // namespace

HttpResponse reply(const HttpRequest& req, int status, std::string body, const std::string& type) {
  HttpResponse res{static_cast<http::status>(status), req.version()};
  res.set(http::field::server, "calbenchd");
  res.set(http::field::content_type, type);
  res.set(http::field::cache_control, "no-store");
  res.keep_alive(req.keep_alive());
  res.body() = std::move(body);
  res.prepare_payload();
  return res;
}

HttpResponse json_reply(const HttpRequest& req, int status, const json& body) {
  return reply(req, status, body.dump(2, ' ', false, json::error_handler_t::replace) + "\n",
               "application/json");
}

HttpResponse error_reply(const HttpRequest& req, int status, const std::string& message) {
  return json_reply(req, status, {{"error", message}, {"status", status}});
}

// An answer to a request that could not be read whole: the connection ends after it.
HttpResponse closing_error(int status, const std::string& message) {
  HttpRequest req;
  req.version(11);
  auto res = error_reply(req, status, message);
  res.keep_alive(false);
  return res;
}

HttpResponse unauthorized(const HttpRequest& req, bool stale_session) {
  return error_reply(req, 401,
                     stale_session
                         ? "the session has expired or was ended: sign in again with the token "
                           "(POST /api/v1/session)"
                         : "missing or wrong token: send \"Authorization: Bearer <token>\"");
}

HttpResponse csrf_refused(const HttpRequest& req) {
  return error_reply(req, 403,
                     "missing or wrong CSRF token: a request made with the session cookie "
                     "that changes something must send the session's csrf_token in " +
                         std::string(csrf_header_name));
}

std::string_view view(boost::beast::string_view s) { return {s.data(), s.size()}; }

bool mutating(const HttpRequest& req) {
  return req.method() != http::verb::get && req.method() != http::verb::head;
}

std::string_view path_of(std::string_view target) {
  if (const auto q = target.find('?'); q != std::string_view::npos) target = target.substr(0, q);
  return target;
}

namespace {

std::string_view trimmed(std::string_view s) {
  while (!s.empty() && (s.front() == ' ' || s.front() == '\t')) s.remove_prefix(1);
  while (!s.empty() && (s.back() == ' ' || s.back() == '\t')) s.remove_suffix(1);
  return s;
}

// The standard view as Beast's (Boost's in 1.74).
boost::beast::string_view beast_view(std::string_view s) { return {s.data(), s.size()}; }

bool same_ignoring_case(std::string_view a, std::string_view b) {
  return boost::beast::iequals(beast_view(a), beast_view(b));
}

// The quality an Accept header gives the media type `type` ("text/plain"), RFC 9110 12.5.1: that
// of the most specific range that matches it (the type itself, then "text/*", then "*/*"; the
// highest where one is named twice), 1 without a q and 0 for a q that is no number from 0 to 1;
// nullopt when no range matches it.
std::optional<double> accept_quality(std::string_view accept, std::string_view type) {
  const std::string_view major = type.substr(0, type.find('/'));
  int best_specificity = -1;  // 2: the type, 1: "major/*", 0: "*/*"
  double quality_found = 0;
  while (!accept.empty()) {
    const auto comma = accept.find(',');
    const std::string_view range = accept.substr(0, comma);
    accept = comma == std::string_view::npos ? std::string_view() : accept.substr(comma + 1);
    const auto semicolon = range.find(';');
    const std::string_view media = trimmed(range.substr(0, semicolon));
    const auto slash = media.find('/');
    if (slash == std::string_view::npos) continue;
    int specificity = -1;
    if (same_ignoring_case(media, type))
      specificity = 2;
    else if (media.substr(slash) == "/*" && same_ignoring_case(media.substr(0, slash), major))
      specificity = 1;
    else if (media == "*/*")
      specificity = 0;
    if (specificity < 0 || specificity < best_specificity) continue;
    double quality = 1;
    if (semicolon != std::string_view::npos)
      for (const auto& [name, value] : http::param_list(beast_view(range.substr(semicolon)))) {
        if (!boost::beast::iequals(name, "q")) continue;  // RFC 9110 12.4.2: q or Q
        const std::string_view number = view(value);
        double q = 0;
        const auto [end, ec] = std::from_chars(number.data(), number.data() + number.size(), q);
        quality =
            ec == std::errc() && end == number.data() + number.size() && q >= 0 && q <= 1 ? q : 0;
      }
    quality_found = specificity > best_specificity ? quality : std::max(quality_found, quality);
    best_specificity = specificity;
  }
  if (best_specificity < 0) return std::nullopt;
  return quality_found;
}

}  // namespace

bool accepts_plain_text(const HttpRequest& req) {
  // Every Accept field of the request, as one list (RFC 9110 5.3).
  std::string accept;
  for (auto [it, end] = req.equal_range(http::field::accept); it != end; ++it) {
    if (!accept.empty()) accept += ',';
    accept += view(it->value());
  }
  if (accept.empty()) return false;
  const double text = accept_quality(accept, "text/plain").value_or(0);
  const double json_quality = accept_quality(accept, "application/json").value_or(0);
  return text > 0 && text > json_quality;
}

bool query_flag(std::string_view target, std::string_view name) {
  const auto q = target.find('?');
  if (q == std::string_view::npos) return false;
  std::string_view rest = target.substr(q + 1);
  while (!rest.empty()) {
    const auto amp = rest.find('&');
    const std::string_view pair = rest.substr(0, amp);
    if (pair.substr(0, pair.find('=')) == name) return true;
    if (amp == std::string_view::npos) break;
    rest = rest.substr(amp + 1);
  }
  return false;
}

std::string shown(std::string_view s) {
  constexpr std::size_t max_shown = 80;
  return s.size() <= max_shown ? std::string(s) : std::string(s.substr(0, max_shown)) + "...";
}

// "/a/b/c" -> {"a", "b", "c"}; nullopt when there are too many segments or one is too long, so
// that nothing downstream ever sees unbounded client text.
std::optional<std::vector<std::string_view>> split_path(std::string_view path) {
  if (path.empty() || path.front() != '/') return std::nullopt;
  std::vector<std::string_view> segments;
  std::size_t start = 1;
  for (;;) {
    const auto slash = path.find('/', start);
    const auto segment =
        path.substr(start, slash == std::string_view::npos ? path.npos : slash - start);
    if (segment.size() > max_segment_bytes || segments.size() == max_path_segments)
      return std::nullopt;
    segments.push_back(segment);
    if (slash == std::string_view::npos) return segments;
    start = slash + 1;
  }
}

// The characters of a run id (docs/file-formats.md "Run directory"), checked before the manager
// sees it.
bool plausible_run_id(std::string_view id) {
  if (id.empty() || id.size() > max_run_id_bytes) return false;
  const auto alnum = [](char c) {
    return (c >= '0' && c <= '9') || (c >= 'a' && c <= 'z') || (c >= 'A' && c <= 'Z');
  };
  if (!alnum(id.front())) return false;
  for (const char c : id)
    if (!alnum(c) && c != '_' && c != '-') return false;
  return true;
}

bool lower_case_file_name(std::string_view s) {
  if (s.empty()) return false;
  for (const char c : s)
    if (!((c >= 'a' && c <= 'z') || c == '.')) return false;
  return true;
}

std::string set_cookie(std::string_view value, bool expire) {
  std::string c = std::string(session_cookie_name) + "=" + std::string(value) +
                  "; Path=/; HttpOnly; SameSite=Strict";
  if (expire) c += "; Max-Age=0";
  return c;
}

// The page and its scripts: nothing but this origin, no inline script, no framing.
void secure_page_headers(HttpResponse& res) {
  res.set("Content-Security-Policy",
          "default-src 'none'; script-src 'self'; style-src 'self'; img-src 'self' data:; "
          "connect-src 'self'; form-action 'none'; frame-ancestors 'none'; base-uri 'none'");
  res.set("X-Content-Type-Options", "nosniff");
  res.set("X-Frame-Options", "DENY");
  res.set("Referrer-Policy", "no-referrer");
}

std::string seconds_text(std::chrono::milliseconds d) {
  std::ostringstream out;
  out << double(d.count()) / 1000.0 << " s";
  return out.str();
}

}  // namespace calbench::daemon
