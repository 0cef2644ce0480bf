#include "history_table.hpp"

#include <array>
#include <charconv>
#include <cmath>
#include <cstdio>

#include "calbench/calibration/uncertainty.hpp"
#include "text_table.hpp"

namespace calbench::tables {

using nlohmann::json;

const ValueNumbers* ListedAxis::value(std::string_view quantity) const {
  for (const auto& [name, numbers] : values)
    if (name == quantity) return &numbers;
  return nullptr;
}

const ListedAxis* ListedCalibration::axis(std::string_view name) const {
  for (const ListedAxis& a : axes)
    if (a.name == name) return &a;
  return nullptr;
}

namespace {

std::string string_member(const json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : "";
}

std::optional<double> number_member(const json& j, const char* key) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_number()) return std::nullopt;
  return it->get<double>();
}

ListedCalibration listed_calibration(const json& c) {
  ListedCalibration listed;
  if (!c.is_object()) return listed;
  listed.ended = string_member(c, "ended");
  listed.run = string_member(c, "run");
  listed.bench = string_member(c, "bench");
  const auto values = c.find("values");
  if (values == c.end() || !values->is_object()) return listed;
  for (const auto& [axis, per_axis] : values->items()) {
    if (!per_axis.is_object()) continue;
    ListedAxis a{axis, !per_axis.empty(), {}};
    for (const auto& [quantity, v] : per_axis.items())
      if (v.is_object())
        a.values.emplace_back(quantity,
                              ValueNumbers{number_member(v, "value"), number_member(v, "u"),
                                           number_member(v, "U"), number_member(v, "k")});
    listed.axes.push_back(std::move(a));
  }
  return listed;
}

}  // namespace

HistoryView history_view(const json& history) {
  HistoryView view;
  view.rest = history;
  if (!history.is_object()) return view;
  view.rest.erase("calibrations");
  const auto calibrations = history.find("calibrations");
  if (calibrations == history.end() || !calibrations->is_array()) return view;
  view.calibrations.reserve(calibrations->size());
  for (const json& c : *calibrations) view.calibrations.push_back(listed_calibration(c));
  return view;
}

namespace {

// printf's "%.{precision}f" (fixed) or "%.{precision}g" (general) of a finite value, with its
// "+" flag where `plus`: std::to_chars with a precision writes printf's digits (a history has
// thousands of cells); a value that is not finite through printf itself.
std::string number_text(double value, std::chars_format format, int precision, bool plus = false) {
  std::array<char, 400> text;
  char* first = text.data();
  if (plus && !std::signbit(value)) *first++ = '+';
  const std::to_chars_result written =
      std::isfinite(value)
          ? std::to_chars(first, text.data() + text.size(), value, format, precision)
          : std::to_chars_result{nullptr, std::errc::value_too_large};
  if (written.ec != std::errc()) {
    char buffer[64];
    const char* pattern =
        format == std::chars_format::fixed ? (plus ? "%+.*f" : "%.*f") : (plus ? "%+.*g" : "%.*g");
    std::snprintf(buffer, sizeof buffer, pattern, precision, value);
    return buffer;
  }
  // At most 63 characters, where printf's 64-byte buffer cut it (as round_gum's text).
  return std::string(text.data(),
                     std::min<std::size_t>(std::size_t(written.ptr - text.data()), 63));
}

// A member of an object by reference (a history holds thousands of values: no copies), null
// when `j` is no object or has no such member.
const json& member(const json& j, const std::string& key) {
  static const json none;
  if (!j.is_object()) return none;
  const auto it = j.find(key);
  return it != j.end() ? *it : none;
}

// Each element of an array member, nothing when it is not one.
const json& elements(const json& j, const std::string& key) {
  static const json empty = json::array();
  const json& m = member(j, key);
  return m.is_array() ? m : empty;
}

const json* number_at(const json& j, const char* key) {
  if (!j.is_object()) return nullptr;
  const auto it = j.find(key);
  return it != j.end() && it->is_number() ? &*it : nullptr;
}

// value +/- u as GUM 7.2.6 rounds it (u to two significant digits, the value to its place),
// appended to a std::string or to the cell a TextTable is writing.
template <class Text>
void append_rounded(Text& out, double value, double u) {
  const calibration::RoundedResult r = calibration::round_gum(value, u);
  if (r.value.front() != '-') out.append("+");
  out.append(r.value);
  out.append(" +/- ");
  out.append(r.uncertainty);
}

std::string rounded(double value, double u) {
  std::string cell;
  append_rounded(cell, value, u);
  return cell;
}

// A calibrated value {"value", "u", "U", "k"}: +/- U (k) where it has U, else +/- u (k = 1).
void value_cell(TextTable& table, const ValueNumbers& v) {
  if (!v.value) {
    table.cell("-");
    return;
  }
  const double x = *v.value;
  if (v.expanded_u && *v.expanded_u > 0) {
    append_rounded(table, x, *v.expanded_u);
    if (v.k) {
      table.append(" (k = ");
      table.append(number_text(*v.k, std::chars_format::fixed, 2));
      table.append(")");
    }
  } else if (v.u && *v.u > 0) {
    append_rounded(table, x, *v.u);
    table.append(" (u, k = 1)");
  } else {
    table.append(number_text(x, std::chars_format::general, 6, true));
  }
  table.end_cell();
}

std::string drift_cell(const json& d) {
  const json* slope = number_at(d, "drift_per_year");
  const json* u = number_at(d, "u_per_year");
  if (!slope || !u) return "not determined: " + text_of(d, "not_determined");
  std::string cell = rounded(slope->get<double>(), u->get<double>());
  if (const json* chi2 = number_at(d, "reduced_chi_square"))
    cell += " (chi2/dof " + number_text(chi2->get<double>(), std::chars_format::general, 2) + ")";
  return cell;
}

std::string agreement_cell(const json& a) {
  const json* en = number_at(a, "en");
  if (!en) return "not determined: " + text_of(a, "not_determined");
  const bool agrees = a.value("agrees", false);
  return "E_n = " + number_text(en->get<double>(), std::chars_format::fixed, 2, true) +
         (agrees ? ": agrees" : ": DOES NOT AGREE (|E_n| > 1)");
}

struct Quantity {
  std::string key, label, unit;
};

std::vector<Quantity> quantities_of(const json& history) {
  std::vector<Quantity> out;
  for (const json& q : elements(history, "quantities"))
    out.push_back({text_of(q, "quantity"), text_of(q, "label"), text_of(q, "unit")});
  return out;
}

std::vector<std::string> axes_of(const json& history) {
  std::vector<std::string> out;
  for (const json& a : elements(history, "axes"))
    if (a.is_string()) out.push_back(a.get<std::string>());
  return out;
}

// A row per axis: the axis, then each quantity's cell of per_axis[axis][quantity].
std::string axes_table(const std::vector<std::string>& headings,
                       const std::vector<std::string>& axes,
                       const std::vector<Quantity>& quantities, const json& per_axis,
                       std::string (*cell_of)(const json&)) {
  std::vector<std::vector<std::string>> rows;
  for (const std::string& axis : axes) {
    std::vector<std::string> row = {axis};
    const json& of_axis = member(per_axis, axis);
    for (const Quantity& q : quantities) row.push_back(cell_of(member(of_axis, q.key)));
    rows.push_back(std::move(row));
  }
  return text_table(headings, rows);
}

std::string calibrations_table(const std::vector<ListedCalibration>& calibrations,
                               const std::vector<Quantity>& quantities,
                               const std::vector<std::string>& axes) {
  std::vector<std::string> headings = {"date", "run", "bench", "axis"};
  for (const Quantity& q : quantities) headings.push_back(q.label + " (" + q.unit + ")");
  TextTable table(std::move(headings));
  // A row: the date, run and bench of the first axis, the axis, each value +/- U (k = 2.00).
  table.reserve(calibrations.size() * axes.size(), 40 + 36 * quantities.size());
  static const ValueNumbers none;
  for (const ListedCalibration& c : calibrations) {
    bool first = true;
    for (const std::string& axis : axes) {
      const ListedAxis* values = c.axis(axis);
      if (!values || !values->has_members) continue;
      table.cell(first ? std::string_view(c.ended).substr(0, 10) : "");
      table.cell(first ? std::string_view(c.run) : "");
      table.cell(first ? std::string_view(c.bench) : "");
      table.cell(axis);
      for (const Quantity& q : quantities) {
        const ValueNumbers* v = values->value(q.key);
        value_cell(table, v ? *v : none);
      }
      table.end_row();
      first = false;
    }
  }
  return table.text();
}

}  // namespace

std::string history_table(const HistoryView& view) {
  const json& history = view.rest;
  const json& dut = member(history, "dut");
  std::string out = "DUT " + text_of(dut, "serial");
  std::string about = text_of(dut, "manufacturer");
  if (const std::string model = text_of(dut, "model"); !model.empty())
    about += (about.empty() ? "" : " ") + model;
  for (const char* key : {"owner", "customer"})
    if (const std::string v = text_of(dut, key); !v.empty())
      about += (about.empty() ? "" : ", ") + std::string(key) + " " + v;
  if (!about.empty()) out += " (" + about + ")";
  const std::vector<ListedCalibration>& calibrations = view.calibrations;
  out += ": " + std::to_string(calibrations.size()) +
         (calibrations.size() == 1 ? " calibration\n" : " calibrations\n");
  const std::vector<Quantity> quantities = quantities_of(history);
  const std::vector<std::string> axes = axes_of(history);
  if (!calibrations.empty()) {
    out += "\n" + calibrations_table(calibrations, quantities, axes);
    out +=
        "(tumble model; +/- U, the expanded uncertainty (95 %) with its coverage factor k, rounded "
        "as GUM 7.2.6)\n";
  }

  const json& drift = member(history, "drift");
  if (!axes.empty()) {
    out +=
        "\ndrift per year (a straight line weighted by 1/u^2; +/- its standard uncertainty, k "
        "= 1):\n";
    std::vector<std::string> headings = {"axis"};
    for (const Quantity& q : quantities) headings.push_back(q.label + " (" + q.unit + "/year)");
    out += axes_table(headings, axes, quantities, drift, drift_cell);
  }

  const json& agreement = member(history, "agreement");
  if (agreement.is_object()) {
    const json& latest = member(agreement, "latest");
    const json& previous = member(agreement, "previous");
    out += "\nlatest (" + text_of(latest, "run") + ", " + text_of(latest, "date") +
           ") against the previous (" + text_of(previous, "run") + ", " +
           text_of(previous, "date") +
           "): E_n = (x_latest - x_previous) / sqrt(U_latest^2 + U_previous^2)\n";
    std::vector<std::string> headings = {"axis"};
    for (const Quantity& q : quantities) headings.push_back(q.label);
    out += axes_table(headings, axes, quantities, member(agreement, "axes"), agreement_cell);
  } else if (!calibrations.empty()) {
    out += "\nno E_n: one calibration, nothing to compare it with\n";
  }

  const json& others = elements(history, "other_runs");
  if (!others.empty()) {
    out += "\nruns that did not complete (no calibration):";
    for (const json& r : others) out += " " + text_of(r, "run") + " (" + text_of(r, "state") + ")";
    out += "\n";
  }
  return out;
}

std::string history_table(const json& history) { return history_table(history_view(history)); }

}  // namespace calbench::tables
