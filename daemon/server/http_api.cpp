#include "http_api.hpp"

#include <sstream>

#include "../engine/manager.hpp"
#include "../run/store_sink.hpp"
#include "calbench/jsonio/text.hpp"
#include "http_records.hpp"
#include "web_assets.hpp"

namespace calbench::daemon {

namespace http = boost::beast::http;
using nlohmann::json;

HttpResponse api_request(Manager& manager, const HttpRequest& req) {
  const bool get = req.method() == http::verb::get;
  const bool post = req.method() == http::verb::post;
  const std::string_view path = path_of(view(req.target()));
  const auto not_found = [&] { return error_reply(req, 404, "no such resource: " + shown(path)); };
  const auto result = [&](const ApiResult& r) {
    if (!r.text) return json_reply(req, r.status, r.body);
    std::ostringstream body;  // laid out as json_reply lays out a tree
    jsonio::write_indented(body, *r.text, 2);
    body << "\n";
    return reply(req, r.status, std::move(body).str(), "application/json");
  };

  const auto segments = split_path(path);
  if (!segments || segments->size() < 3 || (*segments)[0] != "api" || (*segments)[1] != "v1")
    return not_found();
  const auto& s = *segments;
  // The lab's records (http_records.hpp): DUTs, assets, certificates, histories.
  if (is_records_resource(s[2]))
    return records_request(manager.record_store(), manager.store_writer().bench_id(), req, s);
  if (s.size() == 3) {
    if (s[2] == "bench") {
      if (!get) return error_reply(req, 405, "use GET");
      return result(manager.bench_status());
    }
    if (s[2] == "sequences") {
      if (!get) return error_reply(req, 405, "use GET");
      json list = json::array();
      for (const auto& q : shipped_sequences())
        list.push_back({{"name", q.name}, {"text", q.text}});
      return json_reply(req, 200, {{"sequences", list}});
    }
    if (s[2] == "runs") {
      if (post) return result(manager.submit(req.body()));
      if (get) return result(manager.list_runs());
      return error_reply(req, 405, "use GET or POST");
    }
    return not_found();
  }
  if (s[2] != "runs" || s.size() > 5 || s[3].empty()) return not_found();
  if (!plausible_run_id(s[3])) return error_reply(req, 404, "no run " + shown(s[3]));
  const std::string id(s[3]);
  const std::string what = s.size() == 5 ? std::string(s[4]) : std::string();
  if (s.size() == 5 && !lower_case_file_name(what)) return not_found();
  if (!manager.valid_run_id(id)) return error_reply(req, 404, "no run " + id);
  if (what.empty()) {
    if (!get) return error_reply(req, 405, "use GET");
    return result(manager.run_status(id));
  }
  if (what == "pause" || what == "resume" || what == "abort" || what == "ack") {
    if (!post) return error_reply(req, 405, "use POST");
    return result(manager.control(id, what));
  }
  if (what == "move") {
    if (!post) return error_reply(req, 405, "use POST");
    return result(manager.move_queued(id, req.body()));
  }
  if (!get) return error_reply(req, 405, "use GET");
  // `?optional`: the dashboard asks before a run has them, and "none yet" is then a 204, not a
  // 404 that the browser logs as an error.
  const auto none_yet_is_empty = [&](const ApiResult& r) {
    if (r.status == 404 && query_flag(view(req.target()), "optional"))
      return reply(req, 204, "", "application/json");
    return result(r);
  };
  if (what == "calibration") return none_yet_is_empty(manager.calibration(id));
  if (what == "readings") return none_yet_is_empty(manager.readings(id));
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
  return not_found();
}

}  // namespace calbench::daemon
