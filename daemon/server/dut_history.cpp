#include "dut_history.hpp"

#include <algorithm>
#include <charconv>
#include <chrono>
#include <cmath>
#include <map>
#include <string>

#include "calbench/calibration/drift.hpp"
#include "history_table.hpp"

namespace calbench::daemon {

using nlohmann::json;

namespace {

// The digits s[from, from + count) as a number; nullopt if any is not a digit.
std::optional<int> digits_at(std::string_view s, std::size_t from, std::size_t count) {
  if (from + count > s.size()) return std::nullopt;
  int n = 0;
  for (std::size_t i = from; i < from + count; ++i) {
    if (s[i] < '0' || s[i] > '9') return std::nullopt;
    n = n * 10 + (s[i] - '0');
  }
  return n;
}

json optional_number(const std::optional<double>& v) { return v ? json(*v) : json(nullptr); }

json value_json(const store::CalibratedValue& v) {
  return {{"value", v.value},
          {"u", optional_number(v.u)},
          {"U", optional_number(v.expanded_u)},
          {"k", optional_number(v.k)}};
}

constexpr const char* axes[] = {"X", "Y", "Z"};
constexpr std::size_t axis_count = std::size(axes);
constexpr std::size_t quantity_count = std::size(headline_quantities);

// The time a calibration is dated by: its end (the results are of that day), else its start.
std::optional<double> time_of(const store::RunHeadlines& run) {
  if (const auto t = unix_seconds_of(run.ended_utc)) return t;
  return unix_seconds_of(run.started_utc);
}

// A completed run with its headline values and its time found once (a run holds every model's
// values).
struct Calibration {
  const store::RunHeadlines* run = nullptr;
  const store::CalibratedValue* value[axis_count][quantity_count] = {};
  std::optional<double> time;
};

Calibration headlines_of(const store::RunHeadlines& run) {
  Calibration c;
  c.run = &run;
  c.time = time_of(run);
  for (const store::CalibratedValue& v : run.values)
    for (std::size_t a = 0; a < axis_count; ++a) {
      if (v.axis != axes[a]) continue;
      for (std::size_t q = 0; q < quantity_count; ++q)
        if (v.model == headline_quantities[q].model &&
            v.quantity == headline_quantities[q].quantity)
          c.value[a][q] = &v;
    }
  return c;
}

std::string date_of(const store::RunHeadlines& run) {
  const std::string& t = run.ended_utc.empty() ? run.started_utc : run.ended_utc;
  return t.substr(0, 10);
}

json run_key(const store::RunHeadlines& run) {
  return {{"bench", run.bench_id}, {"run", run.run_id}, {"date", date_of(run)}};
}

// The axes any calibration has a headline value for, in X, Y, Z order.
std::vector<std::size_t> axes_of(const std::vector<Calibration>& calibrations) {
  std::vector<std::size_t> found;
  for (std::size_t a = 0; a < axis_count; ++a) {
    bool has = false;
    for (const Calibration& c : calibrations)
      for (std::size_t q = 0; q < quantity_count && !has; ++q) has = c.value[a][q] != nullptr;
    if (has) found.push_back(a);
  }
  return found;
}

json drift_json(const std::vector<Calibration>& calibrations, std::size_t a, std::size_t q) {
  std::vector<calibration::DatedValue> points;
  points.reserve(calibrations.size());
  std::string missing;
  for (const Calibration& c : calibrations) {
    const store::CalibratedValue* v = c.value[a][q];
    if (!v) continue;  // a calibration without this value (an axis not measured) is no point
    const auto& t = c.time;
    if (!t && missing.empty()) missing = "run " + c.run->run_id + " has no time";
    points.push_back({t.value_or(0), v->value, v->u.value_or(0)});
  }
  const calibration::Drift d = calibration::drift_per_year(points);
  json j = {{"drift_per_year", optional_number(d.per_year)},
            {"u_per_year", optional_number(d.u_per_year)},
            {"reduced_chi_square", optional_number(d.reduced_chi_square)},
            {"points", d.points},
            {"span_years", d.span_years},
            {"unit", std::string(headline_quantities[q].unit) + "/year"}};
  if (!missing.empty()) {
    j["drift_per_year"] = nullptr;
    j["u_per_year"] = nullptr;
    j["not_determined"] = missing;
  } else if (!d.per_year) {
    j["not_determined"] = d.not_determined;
  }
  return j;
}

json agreement_json(const Calibration& latest, const Calibration& previous, std::size_t axis,
                    std::size_t quantity) {
  const store::CalibratedValue* a = latest.value[axis][quantity];
  const store::CalibratedValue* b = previous.value[axis][quantity];
  const std::string what =
      std::string(axes[axis]) + " " + std::string(headline_quantities[quantity].label);
  const auto not_determined = [](const std::string& why) {
    return json{{"en", nullptr}, {"agrees", nullptr}, {"not_determined", why}};
  };
  if (!a || !b)
    return not_determined("run " + (a ? previous : latest).run->run_id + " has no " + what);
  if (!a->expanded_u || !b->expanded_u)
    return not_determined("run " + (a->expanded_u ? previous : latest).run->run_id +
                          " states no expanded uncertainty U of its " + what);
  const calibration::Agreement e =
      calibration::agreement(a->value, *a->expanded_u, b->value, *b->expanded_u);
  if (!e.en) return not_determined(e.not_determined);
  return {{"en", *e.en}, {"agrees", e.agrees}};
}

}  // namespace

std::optional<double> unix_seconds_of(std::string_view s) {
  // YYYY-MM-DDTHH:MM:SS
  if (s.size() < 20 || s[4] != '-' || s[7] != '-' || s[10] != 'T' || s[13] != ':' || s[16] != ':' ||
      s.back() != 'Z')
    return std::nullopt;
  const auto year = digits_at(s, 0, 4), month = digits_at(s, 5, 2), day = digits_at(s, 8, 2);
  const auto hour = digits_at(s, 11, 2), minute = digits_at(s, 14, 2), second = digits_at(s, 17, 2);
  if (!year || !month || !day || !hour || !minute || !second) return std::nullopt;
  double fraction = 0;
  const std::string_view rest = s.substr(19, s.size() - 20);
  if (!rest.empty()) {
    if (rest.front() != '.' || rest.size() < 2 || rest.size() > 10) return std::nullopt;
    double scale = 0.1;
    for (const char c : rest.substr(1)) {
      if (c < '0' || c > '9') return std::nullopt;
      fraction += (c - '0') * scale;
      scale /= 10;
    }
  }
  using namespace std::chrono;
  const year_month_day date{std::chrono::year(*year), std::chrono::month(unsigned(*month)),
                            std::chrono::day(unsigned(*day))};
  if (!date.ok() || *hour > 23 || *minute > 59 || *second > 60) return std::nullopt;
  const auto days = sys_days(date).time_since_epoch().count();
  return double(days) * 86400.0 + *hour * 3600.0 + *minute * 60.0 + *second + fraction;
}

std::vector<store::ValueName> headline_value_names() {
  std::vector<store::ValueName> names;
  for (const HeadlineQuantity& q : headline_quantities)
    names.push_back({std::string(q.model), std::string(q.quantity)});
  return names;
}

json dut_json(const store::Dut& dut) {
  return {{"serial", dut.serial},
          {"manufacturer", dut.manufacturer},
          {"model", dut.model},
          {"owner", dut.owner},
          {"customer", dut.customer},
          {"notes", dut.notes},
          {"registered", dut.registered_utc}};
}

namespace {

// Everything of a history but its calibrations' rows, which the tree and the text each lay out.
struct HistoryParts {
  std::vector<Calibration> calibrations;
  std::vector<std::size_t> axes;  // history_axes: those any calibration has a value of
  json dut, quantities, axis_names, other_runs, drift, agreement;
};

HistoryParts history_parts(const store::Dut& dut, const std::vector<store::RunHeadlines>& runs) {
  HistoryParts parts;
  parts.dut = dut_json(dut);
  parts.calibrations.reserve(runs.size());
  parts.other_runs = json::array();
  for (const store::RunHeadlines& run : runs) {
    if (run.state == "completed")
      parts.calibrations.push_back(headlines_of(run));
    else
      parts.other_runs.push_back({{"bench", run.bench_id},
                                  {"run", run.run_id},
                                  {"state", run.state},
                                  {"started", run.started_utc},
                                  {"ended", run.ended_utc}});
  }
  const std::vector<Calibration>& calibrations = parts.calibrations;
  parts.axes = axes_of(calibrations);

  parts.quantities = json::array();
  for (const HeadlineQuantity& q : headline_quantities)
    parts.quantities.push_back(
        {{"model", q.model}, {"quantity", q.quantity}, {"label", q.label}, {"unit", q.unit}});

  parts.axis_names = json::array();
  parts.drift = json::object();
  for (const std::size_t a : parts.axes) {
    parts.axis_names.push_back(axes[a]);
    for (std::size_t q = 0; q < quantity_count; ++q)
      parts.drift[axes[a]][std::string(headline_quantities[q].quantity)] =
          drift_json(calibrations, a, q);
  }

  parts.agreement = nullptr;
  if (calibrations.size() >= 2) {
    const Calibration& latest = calibrations.back();
    const Calibration& previous = calibrations[calibrations.size() - 2];
    parts.agreement = {{"latest", run_key(*latest.run)}, {"previous", run_key(*previous.run)}};
    for (const std::size_t a : parts.axes)
      for (std::size_t q = 0; q < quantity_count; ++q)
        parts.agreement["axes"][axes[a]][std::string(headline_quantities[q].quantity)] =
            agreement_json(latest, previous, a, q);
  }
  return parts;
}

// The text below writes an object's members in the order nlohmann's objects keep them (by key),
// so that it reads back as the tree dut_history_json builds: the axes and the quantities must be
// listed in that order.
constexpr bool in_key_order() {
  for (std::size_t a = 1; a < axis_count; ++a)
    if (!(std::string_view(axes[a - 1]) < std::string_view(axes[a]))) return false;
  for (std::size_t q = 1; q < quantity_count; ++q)
    if (!(headline_quantities[q - 1].quantity < headline_quantities[q].quantity)) return false;
  return true;
}
static_assert(in_key_order(), "axes and headline_quantities must be sorted by their JSON keys");

void append_json_tree(std::string& out, const json& j) {
  out += j.dump(-1, ' ', false, json::error_handler_t::replace);
}

// A string as JSON: printable ASCII as it is, anything else as nlohmann writes it (its escapes,
// invalid UTF-8 replaced, as the API's other answers).
void append_json_string(std::string& out, const std::string& s) {
  const bool plain = std::all_of(s.begin(), s.end(), [](const char c) {
    const auto u = static_cast<unsigned char>(c);
    return u >= 0x20 && u < 0x80 && c != '"' && c != '\\';
  });
  if (!plain) return append_json_tree(out, json(s));
  out += '"';
  out += s;
  out += '"';
}

// A number as JSON: the shortest digits that read back as the same double, with ".0" after an
// integral one (it stays a floating-point number, as nlohmann writes it); null for NaN and
// infinities, as nlohmann writes those.
void append_json_number(std::string& out, double v) {
  if (!std::isfinite(v)) {
    out += "null";
    return;
  }
  char buffer[32];
  const std::to_chars_result written = std::to_chars(buffer, buffer + sizeof buffer, v);
  const std::string_view digits(buffer, std::size_t(written.ptr - buffer));
  out += digits;
  if (digits.find_first_of(".e") == std::string_view::npos) out += ".0";
}

void append_json_number(std::string& out, const std::optional<double>& v) {
  if (v)
    append_json_number(out, *v);
  else
    out += "null";
}

// One calibration as its member of "calibrations", the same members as dut_history_json's.
void append_calibration_text(std::string& out, const Calibration& c,
                             const std::vector<std::size_t>& history_axes) {
  const store::RunHeadlines& run = *c.run;
  out += "{\"bench\":";
  append_json_string(out, run.bench_id);
  out += ",\"ended\":";
  append_json_string(out, run.ended_utc);
  out += run.equipment_override ? ",\"equipment_override\":true,\"run\":"
                                : ",\"equipment_override\":false,\"run\":";
  append_json_string(out, run.run_id);
  out += ",\"sequence\":";
  append_json_string(out, run.sequence_name);
  out += ",\"started\":";
  append_json_string(out, run.started_utc);
  out += ",\"values\":{";
  bool first_axis = true;
  for (const std::size_t a : history_axes) {
    bool first_quantity = true;
    for (std::size_t q = 0; q < quantity_count; ++q) {
      const store::CalibratedValue* v = c.value[a][q];
      if (!v) continue;
      if (first_quantity) {
        if (!first_axis) out += ',';
        first_axis = false;
        out += '"';
        out += axes[a];
        out += "\":{";
      } else {
        out += ',';
      }
      first_quantity = false;
      out += '"';
      out += headline_quantities[q].quantity;
      out += "\":{\"U\":";
      append_json_number(out, v->expanded_u);
      out += ",\"k\":";
      append_json_number(out, v->k);
      out += ",\"u\":";
      append_json_number(out, v->u);
      out += ",\"value\":";
      append_json_number(out, v->value);
      out += '}';
    }
    if (!first_quantity) out += '}';
  }
  out += "}}";
}

}  // namespace

json dut_history_json(const store::Dut& dut, const std::vector<store::RunHeadlines>& runs) {
  HistoryParts parts = history_parts(dut, runs);
  json listed = json::array();
  for (const Calibration& c : parts.calibrations) {
    json values = json::object();
    for (const std::size_t a : parts.axes)
      for (std::size_t q = 0; q < quantity_count; ++q)
        if (c.value[a][q])
          values[axes[a]][std::string(headline_quantities[q].quantity)] =
              value_json(*c.value[a][q]);
    listed.push_back({{"bench", c.run->bench_id},
                      {"run", c.run->run_id},
                      {"sequence", c.run->sequence_name},
                      {"started", c.run->started_utc},
                      {"ended", c.run->ended_utc},
                      {"equipment_override", c.run->equipment_override},
                      {"values", std::move(values)}});
  }
  return {{"dut", std::move(parts.dut)},
          {"quantities", std::move(parts.quantities)},
          {"axes", std::move(parts.axis_names)},
          {"calibrations", std::move(listed)},
          {"other_runs", std::move(parts.other_runs)},
          {"drift", std::move(parts.drift)},
          {"agreement", std::move(parts.agreement)}};
}

std::string dut_history_text(const store::Dut& dut, const std::vector<store::RunHeadlines>& runs) {
  const HistoryParts parts = history_parts(dut, runs);
  std::string out;
  // Room for each calibration's names and its six values of four numbers, so that the text is
  // seldom copied as it grows.
  out.reserve(1024 + 768 * parts.calibrations.size());
  out += "{\"agreement\":";
  append_json_tree(out, parts.agreement);
  out += ",\"axes\":";
  append_json_tree(out, parts.axis_names);
  out += ",\"calibrations\":[";
  for (std::size_t i = 0; i < parts.calibrations.size(); ++i) {
    if (i > 0) out += ',';
    append_calibration_text(out, parts.calibrations[i], parts.axes);
  }
  out += "],\"drift\":";
  append_json_tree(out, parts.drift);
  out += ",\"dut\":";
  append_json_tree(out, parts.dut);
  out += ",\"other_runs\":";
  append_json_tree(out, parts.other_runs);
  out += ",\"quantities\":";
  append_json_tree(out, parts.quantities);
  out += '}';
  return out;
}

namespace {

// A text as the API's JSON gives it back: invalid UTF-8 replaced as nlohmann replaces it when it
// writes the JSON; plain ASCII (nearly every name) as it is.
std::string as_the_json_gives(const std::string& s) {
  const bool ascii = std::all_of(s.begin(), s.end(),
                                 [](const char c) { return static_cast<unsigned char>(c) < 0x80; });
  if (ascii) return s;
  return json::parse(json(s).dump(-1, ' ', false, json::error_handler_t::replace))
      .get<std::string>();
}

}  // namespace

std::string dut_history_table(const store::Dut& dut, const std::vector<store::RunHeadlines>& runs) {
  HistoryParts parts = history_parts(dut, runs);
  tables::HistoryView view;
  // The members beside the calibrations (a few hundred values) written and read back, so that
  // each is what a client of the JSON reads: invalid UTF-8 replaced, a number that is not
  // finite null.
  const json rest = {
      {"dut", std::move(parts.dut)},         {"quantities", std::move(parts.quantities)},
      {"axes", std::move(parts.axis_names)}, {"other_runs", std::move(parts.other_runs)},
      {"drift", std::move(parts.drift)},     {"agreement", std::move(parts.agreement)}};
  view.rest = json::parse(rest.dump(-1, ' ', false, json::error_handler_t::replace));
  // As the API's text gives them: a number that is not finite is written null, so absent.
  const auto finite_or_absent = [](double v) -> std::optional<double> {
    if (std::isfinite(v)) return v;
    return std::nullopt;
  };
  const auto finite_if_present = [&](const std::optional<double>& v) -> std::optional<double> {
    if (v) return finite_or_absent(*v);
    return std::nullopt;
  };
  view.calibrations.reserve(parts.calibrations.size());
  for (const Calibration& c : parts.calibrations) {
    tables::ListedCalibration& listed = view.calibrations.emplace_back();
    listed.ended = as_the_json_gives(c.run->ended_utc);
    listed.run = as_the_json_gives(c.run->run_id);
    listed.bench = as_the_json_gives(c.run->bench_id);
    for (const std::size_t a : parts.axes) {
      tables::ListedAxis axis{axes[a], true, {}};
      for (std::size_t q = 0; q < quantity_count; ++q)
        if (const store::CalibratedValue* v = c.value[a][q])
          axis.values.emplace_back(
              std::string(headline_quantities[q].quantity),
              tables::ValueNumbers{finite_or_absent(v->value), finite_if_present(v->u),
                                   finite_if_present(v->expanded_u), finite_if_present(v->k)});
      // An axis without any of the values is no member of the calibration's "values".
      if (!axis.values.empty()) listed.axes.push_back(std::move(axis));
    }
  }
  return tables::history_table(view);
}

}  // namespace calbench::daemon
