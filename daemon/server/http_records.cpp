#include "http_records.hpp"

#include <chrono>
#include <map>
#include <span>
#include <string>

#include "calbench/jsonio/parse.hpp"
#include "dut_history.hpp"

namespace calbench::daemon {

namespace http = boost::beast::http;
using nlohmann::json;
using store::StoreError;

namespace {

constexpr std::size_t max_text_bytes = 4096;  // notes and the like
constexpr std::size_t max_name_bytes =
    200;  // a serial (as a sequence names it), an asset number, a signatory

// A problem with the request's body: 400 {"error", "errors": [{"source", "pointer", "reason"}]}.
struct BodyProblem {
  std::string pointer, reason;
};

HttpResponse bad_body(const HttpRequest& req, const std::vector<BodyProblem>& problems) {
  json errors = json::array();
  std::string summary;
  for (const BodyProblem& p : problems) {
    errors.push_back({{"source", "request body"}, {"pointer", p.pointer}, {"reason", p.reason}});
    summary +=
        (summary.empty() ? "" : "; ") + (p.pointer.empty() ? "" : p.pointer + ": ") + p.reason;
  }
  return json_reply(req, 400, {{"error", summary}, {"errors", errors}, {"status", 400}});
}

// A name that goes into a path (a serial, an asset number): printable, no surrounding space.
std::string name_problem(std::string_view s) {
  if (s.empty()) return "must not be empty";
  if (s.size() > max_name_bytes)
    return "is longer than " + std::to_string(max_name_bytes) + " bytes";
  for (const unsigned char c : s)
    if (c < 0x20 || c == 0x7f) return "must not hold control characters";
  if (s.front() == ' ' || s.back() == ' ') return "must not begin or end with a space";
  return "";
}

// The body as an object, or the problem with it.
std::optional<json> object_body(const HttpRequest& req, std::vector<BodyProblem>& problems) {
  std::string error;
  json doc = jsonio::parse_or_discarded(req.body(), &error);
  if (doc.is_discarded()) {
    problems.push_back({"", "the body is not JSON: " + error});
    return std::nullopt;
  }
  if (!doc.is_object()) {
    problems.push_back({"", "the body must be a JSON object"});
    return std::nullopt;
  }
  return doc;
}

// One text field of a body: its key, whether it must be there, whether it is a name (for a path).
struct TextField {
  const char* key;
  bool required;
  bool name;
};

// Reads `fields` of `body` into `out` (by key); every problem, and every key not among the
// fields or `other_keys`, goes to `problems`.
void read_text_fields(const json& body, std::span<const TextField> fields,
                      std::span<const char* const> other_keys,
                      std::map<std::string, std::string>& out, std::vector<BodyProblem>& problems) {
  for (const TextField& f : fields) {
    const auto it = body.find(f.key);
    const std::string pointer = std::string("/") + f.key;
    if (it == body.end() || it->is_null()) {
      if (f.required) problems.push_back({pointer, "is required"});
      continue;
    }
    if (!it->is_string()) {
      problems.push_back({pointer, "must be a string"});
      continue;
    }
    const std::string value = it->get<std::string>();
    const std::string why =
        f.name ? name_problem(value)
               : (value.size() > max_text_bytes
                      ? "is longer than " + std::to_string(max_text_bytes) + " bytes"
                      : "");
    if (!why.empty()) problems.push_back({pointer, why});
    out[f.key] = value;
  }
  for (const auto& [key, value] : body.items()) {
    bool known = false;
    for (const TextField& f : fields) known = known || key == f.key;
    for (const char* other : other_keys) known = known || key == other;
    if (known) continue;
    std::string names;
    for (const TextField& f : fields) names += (names.empty() ? "" : ", ") + std::string(f.key);
    for (const char* other : other_keys) names += ", " + std::string(other);
    problems.push_back({"/" + key, "unknown field (the fields are " + names + ")"});
  }
}

// The status of a StoreError, and its message.
HttpResponse store_error(const HttpRequest& req, const StoreError& e) {
  switch (e.kind()) {
    case StoreError::Kind::not_found:
      return error_reply(req, 404, e.what());
    case StoreError::Kind::duplicate:
      return error_reply(req, 409, e.what());
    case StoreError::Kind::invalid:
      return error_reply(req, 400, e.what());
    case StoreError::Kind::unreachable:
    case StoreError::Kind::refused:
      return error_reply(req, 503, std::string("the record store cannot be used: ") + e.what());
    case StoreError::Kind::bad_location:
    case StoreError::Kind::schema:
      break;
  }
  return error_reply(req, 500, std::string("the record store: ") + e.what());
}

// --- DUTs ----------------------------------------------------------------------------------

constexpr TextField dut_fields[] = {
    {"serial", true, true},  {"manufacturer", false, false}, {"model", false, false},
    {"owner", false, false}, {"customer", false, false},     {"notes", false, false},
};

HttpResponse add_dut(store::RecordStore& records, const HttpRequest& req) {
  std::vector<BodyProblem> problems;
  const auto body = object_body(req, problems);
  std::map<std::string, std::string> f;
  if (body) read_text_fields(*body, dut_fields, {}, f, problems);
  if (!problems.empty()) return bad_body(req, problems);
  store::Dut dut{f["serial"],   f["manufacturer"], f["model"], f["owner"],
                 f["customer"], f["notes"],        ""};
  if (const auto existing = records.dut(dut.serial))
    return error_reply(req, 409,
                       "a DUT with serial " + shown(dut.serial) + " is registered already (" +
                           existing->manufacturer + " " + existing->model + ", since " +
                           existing->registered_utc + ")");
  return json_reply(req, 201, dut_json(records.add_dut(dut)));
}

HttpResponse duts(store::RecordStore& records, const HttpRequest& req,
                  const std::vector<std::string_view>& s) {
  const bool get = req.method() == http::verb::get;
  if (s.size() == 3) {
    if (req.method() == http::verb::post) return add_dut(records, req);
    if (!get) return error_reply(req, 405, "use GET or POST");
    json list = json::array();
    for (const store::Dut& d : records.duts()) list.push_back(dut_json(d));
    return json_reply(req, 200, {{"duts", list}});
  }
  const auto serial = percent_decoded(s[3]);
  if (!serial || !name_problem(*serial).empty())
    return error_reply(req, 404, "no DUT " + shown(s[3]));
  if (s.size() > 5 || (s.size() == 5 && s[4] != "history"))
    return error_reply(req, 404, "no such resource: " + shown(view(req.target())));
  if (!get) return error_reply(req, 405, "use GET");
  const auto dut = records.dut(*serial);
  if (!dut)
    return error_reply(req, 404,
                       "no DUT with serial " + shown(*serial) +
                           " is registered (POST /api/v1/duts, or calbench dut add, registers "
                           "one)");
  if (s.size() == 5) {
    const std::vector<store::RunHeadlines> runs =
        records.headlines_of(*serial, headline_value_names());
    // The answer depends on the request's Accept: said so, for any cache between.
    HttpResponse answer;
    if (accepts_plain_text(req)) {
      answer = reply(req, 200, dut_history_table(*dut, runs), "text/plain; charset=utf-8");
    } else {
      std::string text = dut_history_text(*dut, runs);
      text += '\n';
      answer = reply(req, 200, std::move(text), "application/json");
    }
    answer.set(http::field::vary, "Accept");
    return answer;
  }
  json j = dut_json(*dut);
  j["runs"] = json::array();
  for (const store::RunHeadlines& r : records.headlines_of(*serial, {}))
    j["runs"].push_back({{"bench", r.bench_id},
                         {"run", r.run_id},
                         {"state", r.state},
                         {"started", r.started_utc},
                         {"ended", r.ended_utc}});
  return json_reply(req, 200, j);
}

// --- assets --------------------------------------------------------------------------------

constexpr TextField asset_fields[] = {
    {"kind", true, false},
    {"manufacturer", false, false},
    {"model", false, false},
    {"serial", false, false},
    {"certificate_number", false, false},
    {"issued_date", false, false},
    {"due_date", true, false},
    {"notes", false, false},
};
constexpr const char* asset_other_keys[] = {"asset_number", "stated_uncertainty"};

// Days since 1970 of "YYYY-MM-DD", nullopt for anything else.
std::optional<long> days_of(std::string_view date) {
  const auto t = unix_seconds_of(std::string(date) + "T00:00:00Z");
  if (!t || date.size() != 10) return std::nullopt;
  return long(*t / 86400.0);
}

long today_days() {
  using namespace std::chrono;
  return long(floor<days>(system_clock::now()).time_since_epoch().count());
}

json asset_json(const store::Asset& a) {
  json j = {{"asset_number", a.asset_number},
            {"kind", a.kind},
            {"manufacturer", a.manufacturer},
            {"model", a.model},
            {"serial", a.serial},
            {"certificate_number", a.certificate_number},
            {"issued_date", a.issued_date},
            {"due_date", a.due_date},
            {"stated_uncertainty", a.stated_uncertainty},
            {"notes", a.notes}};
  const auto due = days_of(a.due_date);
  j["days_to_due"] = due ? json(*due - today_days()) : json(nullptr);
  j["past_due"] = due ? json(*due < today_days()) : json(nullptr);
  return j;
}

std::optional<store::Asset> asset_of_body(const HttpRequest& req, const std::string& number,
                                          std::vector<BodyProblem>& problems) {
  const auto body = object_body(req, problems);
  if (!body) return std::nullopt;
  std::map<std::string, std::string> f;
  read_text_fields(*body, asset_fields, asset_other_keys, f, problems);
  if (const auto it = body->find("asset_number"); it != body->end())
    if (!it->is_string() || it->get<std::string>() != number)
      problems.push_back(
          {"/asset_number", "must be the path's asset number " + shown(number) + " (or left out)"});
  const std::string& kind = f["kind"];
  if (!kind.empty() && kind != "meter" && kind != "stage" && kind != "environment")
    problems.push_back({"/kind", "must be \"meter\", \"stage\" or \"environment\""});
  const auto issued = days_of(f["issued_date"]);
  const auto due = days_of(f["due_date"]);
  if (!f["issued_date"].empty() && !issued)
    problems.push_back({"/issued_date", "must be a calendar date YYYY-MM-DD"});
  if (body->contains("due_date") && !due)
    problems.push_back({"/due_date", "must be a calendar date YYYY-MM-DD"});
  if (issued && due && *due < *issued)
    problems.push_back({"/due_date", "is before the issued date " + f["issued_date"]});
  json stated = nullptr;
  if (const auto it = body->find("stated_uncertainty"); it != body->end() && !it->is_null()) {
    if (!it->is_object() || !it->contains("source") || !(*it)["source"].is_string() ||
        (it->contains("terms") && !(*it)["terms"].is_object()))
      problems.push_back({"/stated_uncertainty",
                          "must be null or {\"source\": \"...\", \"terms\": {...}} "
                          "(docs/file-formats.md)"});
    else
      stated = *it;
  }
  if (!problems.empty()) return std::nullopt;
  return store::Asset{number,           kind,          f["manufacturer"],
                      f["model"],       f["serial"],   f["certificate_number"],
                      f["issued_date"], f["due_date"], stated,
                      f["notes"]};
}

HttpResponse assets(store::RecordStore& records, const HttpRequest& req,
                    const std::vector<std::string_view>& s) {
  const bool get = req.method() == http::verb::get;
  if (s.size() == 3) {
    if (req.method() == http::verb::post) {
      // Adds a new asset: the number must not be registered yet (PUT replaces one).
      std::vector<BodyProblem> problems;
      const auto body = object_body(req, problems);
      std::string number;
      if (body) {
        const auto it = body->find("asset_number");
        if (it == body->end() || !it->is_string())
          problems.push_back({"/asset_number", "is required (a string)"});
        else if (number = it->get<std::string>(); !name_problem(number).empty())
          problems.push_back({"/asset_number", name_problem(number)});
      }
      if (!problems.empty()) return bad_body(req, problems);
      const auto asset = asset_of_body(req, number, problems);
      if (!asset) return bad_body(req, problems);
      if (const auto existing = records.asset(number))
        return error_reply(req, 409,
                           "asset " + shown(number) + " is registered already (" +
                               (existing->certificate_number.empty()
                                    ? std::string("no certificate")
                                    : "certificate " + existing->certificate_number) +
                               ", due " + existing->due_date + "): calbench asset add --replace " +
                               "(PUT /api/v1/assets/NUMBER) replaces it");
      records.put_asset(*asset);
      return json_reply(req, 201, asset_json(*asset));
    }
    if (!get) return error_reply(req, 405, "use GET or POST");
    json list = json::array();
    for (const store::Asset& a : records.assets()) list.push_back(asset_json(a));
    return json_reply(req, 200, {{"assets", list}});
  }
  const auto number = percent_decoded(s[3]);
  if (s.size() > 4 || !number || !name_problem(*number).empty())
    return error_reply(req, 404, "no asset " + shown(s[3]));
  if (get) {
    const auto a = records.asset(*number);
    if (!a) return error_reply(req, 404, "no asset " + shown(*number) + " is registered");
    return json_reply(req, 200, asset_json(*a));
  }
  if (req.method() != http::verb::put) return error_reply(req, 405, "use GET or PUT");
  std::vector<BodyProblem> problems;
  const auto asset = asset_of_body(req, *number, problems);
  if (!asset) return bad_body(req, problems);
  const bool existed = records.asset(*number).has_value();
  records.put_asset(*asset);
  return json_reply(req, existed ? 200 : 201, asset_json(*asset));
}

// --- certificates --------------------------------------------------------------------------

json revision_json(const store::Certificate& c) {
  return {{"number", c.number},     {"revision", c.revision}, {"bench", c.bench_id},
          {"run", c.run_id},        {"dut", c.dut_serial},    {"signatory", c.signatory},
          {"issued", c.issued_utc}, {"reason", c.reason}};
}

json certificate_json(const std::vector<store::Certificate>& revisions) {
  const store::Certificate& latest = revisions.back();
  json j = revision_json(latest);
  j["revisions"] = json::array();
  for (const store::Certificate& c : revisions) j["revisions"].push_back(revision_json(c));
  return j;
}

constexpr TextField issue_fields[] = {
    {"run", true, true}, {"signatory", true, true}, {"bench", false, true}};
constexpr TextField reissue_fields[] = {{"signatory", true, true}, {"reason", true, false}};

HttpResponse issue(store::RecordStore& records, std::string_view bench_id, const HttpRequest& req) {
  std::vector<BodyProblem> problems;
  const auto body = object_body(req, problems);
  std::map<std::string, std::string> f;
  if (body) read_text_fields(*body, issue_fields, {}, f, problems);
  if (!problems.empty()) return bad_body(req, problems);
  const std::string bench = f.count("bench") ? f["bench"] : std::string(bench_id);
  const std::string& id = f["run"];
  const auto run = records.run(bench, id);
  if (!run)
    return error_reply(req, 404,
                       "run " + shown(id) + " of bench " + shown(bench) +
                           " is not in the record store (a run is recorded there when it ends)");
  // The store records a run when it starts and again after its end, off the engine's thread.
  if (run->state == "running")
    return error_reply(req, 409,
                       "run " + id +
                           " is recorded as running: the record store has not yet recorded its "
                           "end; a certificate can be issued once it has ended completed");
  if (run->state != "completed")
    return error_reply(req, 409,
                       "run " + id + " ended " + run->state +
                           ": only a completed calibration can be issued a certificate");
  if (run->dut_serial.empty())
    return error_reply(req, 409,
                       "run " + id +
                           " names no DUT: a certificate must identify the item "
                           "calibrated (the sequence's dut)");
  if (const auto held = records.certificates_of(bench, id); !held.empty())
    return error_reply(req, 409,
                       "run " + id + " has certificate " + held.back().number +
                           " already (revision " + std::to_string(held.back().revision) +
                           "): re-issue it (calbench certificate reissue " + held.back().number +
                           ", or POST /api/v1/certificates/" + held.back().number + "/revisions)");
  const store::Certificate c = records.issue_certificate(bench, id, f["signatory"]);
  return json_reply(req, 201, certificate_json(records.certificate(c.number)));
}

HttpResponse certificates(store::RecordStore& records, std::string_view bench_id,
                          const HttpRequest& req, const std::vector<std::string_view>& s) {
  if (s.size() == 3) {
    if (req.method() != http::verb::post) return error_reply(req, 405, "use POST");
    return issue(records, bench_id, req);
  }
  const auto number = percent_decoded(s[3]);
  if (s.size() > 5 || !number || !name_problem(*number).empty() ||
      (s.size() == 5 && s[4] != "revisions"))
    return error_reply(req, 404, "no such resource: " + shown(view(req.target())));
  const auto revisions = records.certificate(*number);
  if (revisions.empty()) return error_reply(req, 404, "no certificate " + shown(*number));
  if (s.size() == 4) {
    if (req.method() != http::verb::get) return error_reply(req, 405, "use GET");
    return json_reply(req, 200, certificate_json(revisions));
  }
  if (req.method() != http::verb::post) return error_reply(req, 405, "use POST");
  std::vector<BodyProblem> problems;
  const auto body = object_body(req, problems);
  std::map<std::string, std::string> f;
  if (body) read_text_fields(*body, reissue_fields, {}, f, problems);
  if (f.count("reason") && f["reason"].find_first_not_of(' ') == std::string::npos)
    problems.push_back({"/reason", "must say why the certificate is re-issued"});
  if (!problems.empty()) return bad_body(req, problems);
  records.reissue_certificate(*number, f["signatory"], f["reason"]);
  return json_reply(req, 201, certificate_json(records.certificate(*number)));
}

}  // namespace

bool is_records_resource(std::string_view resource) {
  return resource == "duts" || resource == "assets" || resource == "certificates";
}

std::optional<std::string> percent_decoded(std::string_view segment) {
  std::string out;
  out.reserve(segment.size());
  const auto hex = [](char c) -> int {
    if (c >= '0' && c <= '9') return c - '0';
    if (c >= 'a' && c <= 'f') return c - 'a' + 10;
    if (c >= 'A' && c <= 'F') return c - 'A' + 10;
    return -1;
  };
  for (std::size_t i = 0; i < segment.size(); ++i) {
    char c = segment[i];
    if (c == '%') {
      if (i + 2 >= segment.size()) return std::nullopt;
      const int high = hex(segment[i + 1]), low = hex(segment[i + 2]);
      if (high < 0 || low < 0) return std::nullopt;
      c = char(high * 16 + low);
      i += 2;
    }
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) return std::nullopt;
    out.push_back(c);
  }
  return out;
}

HttpResponse records_request(const std::shared_ptr<store::RecordStore>& store,
                             std::string_view bench_id, const HttpRequest& req,
                             const std::vector<std::string_view>& segments) {
  const auto& s = segments;
  if (s.size() < 3 || !is_records_resource(s[2]))
    return error_reply(req, 404, "no such resource: " + shown(view(req.target())));
  if (!store)
    return error_reply(req, 503,
                       "calbenchd has no record store open (its log says why): the lab's "
                       "records are not available");
  try {
    if (s[2] == "duts") return duts(*store, req, s);
    if (s[2] == "assets") return assets(*store, req, s);
    return certificates(*store, bench_id, req, s);
  } catch (const StoreError& e) {
    return store_error(req, e);
  }
}

}  // namespace calbench::daemon
