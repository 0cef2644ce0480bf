#include "dut_history.hpp"

#include <chrono>
#include <map>
#include <string>

#include "calbench/calibration/drift.hpp"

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

const store::CalibratedValue* find_value(const store::StoredRun& run, std::string_view axis,
                                         const HeadlineQuantity& q) {
  for (const store::CalibratedValue& v : run.values)
    if (v.axis == axis && v.model == q.model && v.quantity == q.quantity) return &v;
  return nullptr;
}

json value_json(const store::CalibratedValue& v) {
  return {{"value", v.value},
          {"u", optional_number(v.u)},
          {"U", optional_number(v.expanded_u)},
          {"k", optional_number(v.k)}};
}

// The time a calibration is dated by: its end (the results are of that day), else its start.
std::optional<double> time_of(const store::StoredRun& run) {
  if (const auto t = unix_seconds_of(run.ended_utc)) return t;
  return unix_seconds_of(run.started_utc);
}

std::string date_of(const store::StoredRun& run) {
  const std::string& t = run.ended_utc.empty() ? run.started_utc : run.ended_utc;
  return t.substr(0, 10);
}

json run_key(const store::StoredRun& run) {
  return {{"bench", run.bench_id}, {"run", run.run_id}, {"date", date_of(run)}};
}

constexpr const char* axes[] = {"X", "Y", "Z"};

// The axes any calibration has a headline value for, in X, Y, Z order.
std::vector<std::string> axes_of(const std::vector<const store::StoredRun*>& calibrations) {
  std::vector<std::string> found;
  for (const char* axis : axes)
    for (const store::StoredRun* run : calibrations) {
      bool has = false;
      for (const HeadlineQuantity& q : headline_quantities) has = has || find_value(*run, axis, q);
      if (has) {
        found.emplace_back(axis);
        break;
      }
    }
  return found;
}

json drift_json(const std::vector<const store::StoredRun*>& calibrations, const std::string& axis,
                const HeadlineQuantity& q) {
  std::vector<calibration::DatedValue> points;
  std::string missing;
  for (const store::StoredRun* run : calibrations) {
    const store::CalibratedValue* v = find_value(*run, axis, q);
    if (!v) continue;  // a calibration without this value (an axis not measured) is no point
    const auto t = time_of(*run);
    if (!t && missing.empty()) missing = "run " + run->run_id + " has no time";
    points.push_back({t.value_or(0), v->value, v->u.value_or(0)});
  }
  const calibration::Drift d = calibration::drift_per_year(points);
  json j = {{"drift_per_year", optional_number(d.per_year)},
            {"u_per_year", optional_number(d.u_per_year)},
            {"reduced_chi_square", optional_number(d.reduced_chi_square)},
            {"points", d.points},
            {"span_years", d.span_years},
            {"unit", std::string(q.unit) + "/year"}};
  if (!missing.empty()) {
    j["drift_per_year"] = nullptr;
    j["u_per_year"] = nullptr;
    j["not_determined"] = missing;
  } else if (!d.per_year) {
    j["not_determined"] = d.not_determined;
  }
  return j;
}

json agreement_json(const store::StoredRun& latest, const store::StoredRun& previous,
                    const std::string& axis, const HeadlineQuantity& q) {
  const store::CalibratedValue* a = find_value(latest, axis, q);
  const store::CalibratedValue* b = find_value(previous, axis, q);
  const auto not_determined = [](const std::string& why) {
    return json{{"en", nullptr}, {"agrees", nullptr}, {"not_determined", why}};
  };
  if (!a || !b)
    return not_determined("run " + (a ? previous : latest).run_id + " has no " + axis + " " +
                          std::string(q.label));
  if (!a->expanded_u || !b->expanded_u)
    return not_determined("run " + (a->expanded_u ? previous : latest).run_id +
                          " states no expanded uncertainty U of its " + axis + " " +
                          std::string(q.label));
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

json dut_json(const store::Dut& dut) {
  return {{"serial", dut.serial},
          {"manufacturer", dut.manufacturer},
          {"model", dut.model},
          {"owner", dut.owner},
          {"customer", dut.customer},
          {"notes", dut.notes},
          {"registered", dut.registered_utc}};
}

json dut_history_json(const store::Dut& dut, const std::vector<store::StoredRun>& runs) {
  std::vector<const store::StoredRun*> calibrations;
  json other_runs = json::array();
  for (const store::StoredRun& run : runs) {
    if (run.state == "completed")
      calibrations.push_back(&run);
    else
      other_runs.push_back({{"bench", run.bench_id},
                            {"run", run.run_id},
                            {"state", run.state},
                            {"started", run.started_utc},
                            {"ended", run.ended_utc}});
  }
  const std::vector<std::string> history_axes = axes_of(calibrations);

  json listed = json::array();
  for (const store::StoredRun* run : calibrations) {
    json values = json::object();
    for (const std::string& axis : history_axes)
      for (const HeadlineQuantity& q : headline_quantities)
        if (const store::CalibratedValue* v = find_value(*run, axis, q))
          values[axis][std::string(q.quantity)] = value_json(*v);
    listed.push_back({{"bench", run->bench_id},
                      {"run", run->run_id},
                      {"sequence", run->sequence_name},
                      {"started", run->started_utc},
                      {"ended", run->ended_utc},
                      {"equipment_override", run->equipment_override},
                      {"values", values}});
  }

  json quantities = json::array();
  for (const HeadlineQuantity& q : headline_quantities)
    quantities.push_back(
        {{"model", q.model}, {"quantity", q.quantity}, {"label", q.label}, {"unit", q.unit}});

  json drift = json::object();
  for (const std::string& axis : history_axes)
    for (const HeadlineQuantity& q : headline_quantities)
      drift[axis][std::string(q.quantity)] = drift_json(calibrations, axis, q);

  json agreement = nullptr;
  if (calibrations.size() >= 2) {
    const store::StoredRun& latest = *calibrations.back();
    const store::StoredRun& previous = *calibrations[calibrations.size() - 2];
    agreement = {{"latest", run_key(latest)}, {"previous", run_key(previous)}};
    for (const std::string& axis : history_axes)
      for (const HeadlineQuantity& q : headline_quantities)
        agreement["axes"][axis][std::string(q.quantity)] =
            agreement_json(latest, previous, axis, q);
  }
  return {{"dut", dut_json(dut)},   {"quantities", quantities}, {"axes", history_axes},
          {"calibrations", listed}, {"other_runs", other_runs}, {"drift", drift},
          {"agreement", agreement}};
}

}  // namespace calbench::daemon
