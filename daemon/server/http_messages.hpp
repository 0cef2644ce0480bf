// The HTTP server's messages: answers laid out one way (JSON bodies as dump(2) and a newline,
// "no-store" caching, the page's security headers), and the checks that keep unbounded client
// text (paths, run ids) from reaching anything downstream.
#pragma once

#include <boost/beast/http.hpp>
#include <chrono>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>
#include <vector>

namespace calbench::daemon {

using HttpRequest = boost::beast::http::request<boost::beast::http::string_body>;
using HttpResponse = boost::beast::http::response<boost::beast::http::string_body>;

// `body` as the answer to `req` (its HTTP version and keep-alive), of Content-Type `type`.
HttpResponse reply(const HttpRequest& req, int status, std::string body, const std::string& type);
// A JSON body as dump(2) and a newline (invalid UTF-8 replaced).
HttpResponse json_reply(const HttpRequest& req, int status, const nlohmann::json& body);
// {"error": message, "status": status}.
HttpResponse error_reply(const HttpRequest& req, int status, const std::string& message);
// An answer to a request that could not be read whole: the connection ends after it.
HttpResponse closing_error(int status, const std::string& message);

// 401: the request proved no right to the API (stale_session: its cookie's session has ended).
HttpResponse unauthorized(const HttpRequest& req, bool stale_session);
// 403: a request with the session cookie that changes something without the session's CSRF
// token.
HttpResponse csrf_refused(const HttpRequest& req);

// Beast's string_view (Boost's in 1.74) as the standard one.
std::string_view view(boost::beast::string_view s);
// Whether the request may change something: any method but GET and HEAD.
bool mutating(const HttpRequest& req);
// The target without its query.
std::string_view path_of(std::string_view target);
// Whether the request's Accept fields ask for text/plain before application/json: text/plain's
// quality (RFC 9110 12.5.1: that of the most specific range naming it, "text/*" or "*/*") above 0
// and above application/json's. Without an Accept field, or with "*/*", JSON, the default.
bool accepts_plain_text(const HttpRequest& req);
// Whether the target's query holds `name` as a key ("?optional", "?a=1&optional=1").
bool query_flag(std::string_view target, std::string_view name);
// A client's text echoed in an error message, cut short: a long path is not sent back whole.
std::string shown(std::string_view s);
// "/a/b/c" -> {"a", "b", "c"}; nullopt when there are too many segments or one is too long.
std::optional<std::vector<std::string_view>> split_path(std::string_view path);
// The characters of a run id (docs/file-formats.md "Run directory"), checked before the manager
// sees it.
bool plausible_run_id(std::string_view id);
// Lower-case letters and dots only: the last segment of a run's resource.
bool lower_case_file_name(std::string_view s);

// The session cookie's Set-Cookie value (HttpOnly, SameSite=Strict); `expire` clears it.
std::string set_cookie(std::string_view value, bool expire);
// The page and its scripts: nothing but this origin, no inline script, no framing.
void secure_page_headers(HttpResponse& res);
// "1.5 s".
std::string seconds_text(std::chrono::milliseconds d);

}  // namespace calbench::daemon
