// report.html: one self-contained page, printable to A4 by a browser: the run's identity and
// measurement conditions, the results per axis rounded by GUM 7.2.6 with U and k, the
// uncertainty budgets, the lack-of-fit verdicts, the three-axis and norm models, and the
// figures (inline SVG): the paper's three per axis with the fitted curve, residuals of the
// paper's method and of the tumble fit with a zero line and the flagged outliers, the Allan
// deviation of dwell positions.
#include <algorithm>
#include <cmath>
#include <limits>
#include <map>
#include <numbers>
#include <ostream>
#include <sstream>
#include <string_view>

#include "calbench/calibration/noise.hpp"
#include "calbench/calibration/uncertainty.hpp"
#include "calbench/jsonio/text.hpp"
#include "run_files.hpp"

namespace calbench::daemon {
namespace {

using nlohmann::json;

std::string escape(std::string_view s) {
  std::string out;
  for (char c : s) {
    switch (c) {
      case '<':
        out += "&lt;";
        break;
      case '>':
        out += "&gt;";
        break;
      case '&':
        out += "&amp;";
        break;
      case '"':
        out += "&quot;";
        break;
      case '\'':
        out += "&#39;";
        break;
      default:
        out += c;
    }
  }
  return out;
}

// escape(s) onto the stream, a run of plain characters at a time.
void write_escaped(std::ostream& out, std::string_view s) {
  std::size_t plain = 0;
  for (std::size_t i = 0; i < s.size(); ++i) {
    const char c = s[i];
    if (c != '<' && c != '>' && c != '&' && c != '"' && c != '\'') continue;
    out.write(s.data() + plain, std::streamsize(i - plain));
    out << escape(s.substr(i, 1));
    plain = i + 1;
  }
  out.write(s.data() + plain, std::streamsize(s.size() - plain));
}

const json empty_object = json::object(), empty_array = json::array();

// j.value(key, fallback) without the copy: a calibration's residuals grow with the run, and
// the page reads them several times.
const json& member(const json& j, const char* key, const json& fallback) {
  if (!j.is_object()) (void)j.value(key, json());  // throws as value() does
  const auto it = j.find(key);
  return it == j.end() ? fallback : *it;
}

// j.value(key, fallback) for a number that the calibration writes as null where it is NaN
// (JSON has no NaN): null reads as NaN again, as the tree it was dumped from had it.
double number_of(const json& j, const char* key, double fallback) {
  const auto it = j.find(key);
  if (it == j.end()) return fallback;
  if (it->is_null()) return std::numeric_limits<double>::quiet_NaN();
  return it->get<double>();
}

std::string fmt(double v, const char* pattern = "%.6g") {
  char b[64];
  std::snprintf(b, sizeof b, pattern, v);
  return b;
}

std::string text_of(const json& j, const char* key) {
  if (!j.is_object() || !j.contains(key) || j.at(key).is_null()) return "";
  const json& v = j.at(key);
  return v.is_string() ? v.get<std::string>() : v.dump();
}

// "Nice numbers" for axis ticks (Heckbert, Graphics Gems 1990): a step of 1, 2 or 5 x 10^n
// that gives about `target` ticks over [lo, hi].
double nice_step(double lo, double hi, int target) {
  const double range = hi - lo;
  if (!(range > 0)) return 1;
  const double raw = range / target;
  const double magnitude = std::pow(10.0, std::floor(std::log10(raw)));
  const double f = raw / magnitude;
  const double nice = f < 1.5 ? 1 : f < 3 ? 2 : f < 7 ? 5 : 10;
  return nice * magnitude;
}

std::string tick_label(double v, double step) {
  const int decimals = std::max(0, -int(std::floor(std::log10(step) + 1e-9)));
  if (std::fabs(v) < step * 1e-6) v = 0;
  return fmt(v, ("%." + std::to_string(decimals) + "f").c_str());
}

struct Series {
  std::vector<double> x, y;
  std::string kind = "points";  // "points", "line", "flagged"
  std::string colour = "#1f5fa8";
};

struct PlotOptions {
  std::string title, x_label, y_label;
  bool log_x = false, log_y = false;
  bool zero_line = false;
  std::optional<std::pair<double, double>> x_range;
};

// A plot of several series, 520 x 300 px: nice-number ticks, titles clear of the tick labels,
// fitted curves as lines, flagged points as red rings.
std::string svg_plot(const PlotOptions& o, const std::vector<Series>& series) {
  const double w = 520, h = 300, left = 78, right = 14, top = 28, bottom = 46;
  double x_lo = 1e300, x_hi = -1e300, y_lo = 1e300, y_hi = -1e300;
  const auto tx = [&](double v) { return o.log_x ? std::log10(v) : v; };
  const auto ty = [&](double v) { return o.log_y ? std::log10(v) : v; };
  for (const Series& s : series)
    for (std::size_t i = 0; i < s.x.size() && i < s.y.size(); ++i) {
      if ((o.log_x && !(s.x[i] > 0)) || (o.log_y && !(s.y[i] > 0))) continue;
      x_lo = std::min(x_lo, tx(s.x[i]));
      x_hi = std::max(x_hi, tx(s.x[i]));
      y_lo = std::min(y_lo, ty(s.y[i]));
      y_hi = std::max(y_hi, ty(s.y[i]));
    }
  if (x_lo > x_hi) return "";
  if (o.x_range) {
    x_lo = o.x_range->first;
    x_hi = o.x_range->second;
  }
  if (o.zero_line) {
    y_lo = std::min(y_lo, 0.0);
    y_hi = std::max(y_hi, 0.0);
  }
  if (y_hi - y_lo < 1e-300 + 1e-12 * std::fabs(y_hi)) {
    const double pad = std::max(std::fabs(y_hi) * 1e-3, 1e-12);
    y_lo -= pad;
    y_hi += pad;
  }
  if (x_hi - x_lo <= 0) x_hi = x_lo + 1;
  // Widen to whole tick steps so that the frame starts and ends on a labelled value.
  const double ys = o.log_y ? 1.0 : nice_step(y_lo, y_hi, 5);
  y_lo = std::floor(y_lo / ys + 1e-9) * ys;
  y_hi = std::ceil(y_hi / ys - 1e-9) * ys;
  if (y_hi <= y_lo) y_hi = y_lo + ys;
  const double xs = o.log_x ? 1.0 : nice_step(x_lo, x_hi, 6);
  if (o.log_x) {
    x_lo = std::floor(x_lo);
    x_hi = std::ceil(x_hi);
    if (x_hi <= x_lo) x_hi = x_lo + 1;
  }
  const double pw = w - left - right, ph = h - top - bottom;
  const auto px = [&](double v) { return left + (tx(v) - x_lo) / (x_hi - x_lo) * pw; };
  const auto py = [&](double v) { return top + (1 - (ty(v) - y_lo) / (y_hi - y_lo)) * ph; };
  std::ostringstream s;
  s << "<svg xmlns='http://www.w3.org/2000/svg' width='" << w << "' height='" << h
    << "' viewBox='0 0 " << w << " " << h << "' font-size='11' font-family='sans-serif'>"
    << "<text x='" << left + pw / 2 << "' y='16' text-anchor='middle' font-weight='bold'>"
    << escape(o.title) << "</text><rect x='" << left << "' y='" << top << "' width='" << pw
    << "' height='" << ph << "' fill='none' stroke='#555'/>";
  for (double v = std::ceil(x_lo / xs - 1e-9) * xs; v <= x_hi + 1e-9 * xs; v += xs) {
    const double X = left + (v - x_lo) / (x_hi - x_lo) * pw;
    s << "<line x1='" << X << "' x2='" << X << "' y1='" << top + ph << "' y2='" << top + ph + 4
      << "' stroke='#555'/><text x='" << X << "' y='" << top + ph + 16 << "' text-anchor='middle'>"
      << (o.log_x ? "1e" + tick_label(v, 1) : tick_label(v, xs)) << "</text>";
  }
  for (double v = y_lo; v <= y_hi + 1e-9 * ys; v += ys) {
    const double Y = top + (1 - (v - y_lo) / (y_hi - y_lo)) * ph;
    s << "<line x1='" << left - 4 << "' x2='" << left << "' y1='" << Y << "' y2='" << Y
      << "' stroke='#555'/><line x1='" << left << "' x2='" << left + pw << "' y1='" << Y << "' y2='"
      << Y << "' stroke='#eee'/><text x='" << left - 6 << "' y='" << Y + 4 << "' text-anchor='end'>"
      << (o.log_y ? "1e" + tick_label(v, 1) : tick_label(v, ys)) << "</text>";
  }
  if (o.zero_line && !o.log_y)
    s << "<line x1='" << left << "' x2='" << left + pw << "' y1='" << py(0) << "' y2='" << py(0)
      << "' stroke='#000' stroke-width='1'/>";
  s << "<text x='" << left + pw / 2 << "' y='" << h - 8 << "' text-anchor='middle'>"
    << escape(o.x_label) << "</text><text transform='translate(14," << top + ph / 2
    << ") rotate(-90)' text-anchor='middle'>" << escape(o.y_label) << "</text>";
  for (const Series& ser : series) {
    if (ser.kind == "line") {
      s << "<polyline fill='none' stroke='" << ser.colour << "' stroke-width='1.2' points='";
      for (std::size_t i = 0; i < ser.x.size(); ++i) {
        if ((o.log_x && !(ser.x[i] > 0)) || (o.log_y && !(ser.y[i] > 0))) continue;
        s << fmt(px(ser.x[i]), "%.2f") << "," << fmt(py(ser.y[i]), "%.2f") << " ";
      }
      s << "'/>";
      continue;
    }
    for (std::size_t i = 0; i < ser.x.size(); ++i) {
      if ((o.log_x && !(ser.x[i] > 0)) || (o.log_y && !(ser.y[i] > 0))) continue;
      if (ser.kind == "flagged")
        s << "<circle cx='" << fmt(px(ser.x[i]), "%.2f") << "' cy='" << fmt(py(ser.y[i]), "%.2f")
          << "' r='5' fill='none' stroke='#c00' stroke-width='1.5'><title>flagged outlier</title>"
             "</circle>";
      else
        s << "<circle cx='" << fmt(px(ser.x[i]), "%.2f") << "' cy='" << fmt(py(ser.y[i]), "%.2f")
          << "' r='2.4' fill='" << ser.colour << "'/>";
    }
  }
  s << "</svg>";
  return std::move(s).str();  // its buffer, not a copy: a figure of 1080 points is ~0.1 MB
}

// "value +/- U (k = ...)" rounded by GUM 7.2.6 when a budget is there, else the value with its
// fit-only standard uncertainty, labelled so.
std::string budget_cell(const json& value, const json& fit_u, const json& budget) {
  if (value.is_null() || !value.is_number()) return "<td>not determined</td>";
  if (budget.is_object() && budget.contains("U")) {
    const auto r = calibration::round_gum(value.get<double>(), number_of(budget, "U", 0.0));
    return "<td>" + r.value + " &plusmn; " + r.uncertainty +
           " <small>(k = " + fmt(number_of(budget, "k", 2.0), "%.2f") + ")</small></td>";
  }
  if (fit_u.is_number()) {
    const auto r = calibration::round_gum(value.get<double>(), fit_u.get<double>());
    return "<td>" + r.value + " <small>(u = " + r.uncertainty + ", fit only, k = 1)</small></td>";
  }
  return "<td>" + fmt(value.get<double>()) + "</td>";
}

std::string plain_cell(const json& v, const char* pattern = "%.6g") {
  if (!v.is_number()) return "<td>&ndash;</td>";
  return "<td>" + fmt(v.get<double>(), pattern) + "</td>";
}

std::string verdict(const json& section) {
  if (!section.is_object() || !section.contains("lack_of_fit")) return "not checked";
  const json& l = section.at("lack_of_fit");
  if (!l.value("p_value", json()).is_number()) return escape(l.value("basis", "not checked"));
  const std::string p =
      fmt(number_of(l, "p_value", std::numeric_limits<double>::quiet_NaN()), "%.3g");
  const std::string stat = fmt(number_of(l, "statistic", 0.0), "%.3g");
  return l.value("rejected", false)
             ? "<span class='rejected'>rejected</span> (reduced &chi;&sup2; " + stat +
                   ", p = " + p + ")"
             : "fits (reduced &chi;&sup2; " + stat + ", p = " + p + ")";
}

std::string budget_table(const std::string& axis, const std::string& key, const json& b) {
  std::ostringstream h;
  h << "<table class='budget'><caption>Axis " << escape(axis) << ": " << escape(key) << " ("
    << escape(b.value("unit", "")) << ")</caption><tr><th>source</th><th>type</th>"
    << "<th>distribution</th><th>u(x<sub>i</sub>)</th><th>unit</th><th>c<sub>i</sub></th>"
    << "<th>u<sub>i</sub>(y)</th><th>&nu;<sub>i</sub></th></tr>";
  for (const json& c : b.value("contributions", json::array())) {
    const bool counted = c.value("counted", true);
    h << "<tr" << (counted ? "" : " class='uncounted'") << "><td class='l'>"
      << escape(c.value("source", "")) << (counted ? "" : " (shown, not counted)") << "</td><td>"
      << escape(c.value("type", "")) << "</td><td>" << escape(c.value("distribution", ""))
      << "</td>" << plain_cell(c.value("value", json()), "%.3g") << "<td>"
      << escape(c.value("unit", "")) << "</td>"
      << plain_cell(c.value("sensitivity", json()), "%.4g")
      << plain_cell(c.value("contribution", json()), "%.3g") << "<td>"
      << (c.value("dof", json()).is_number() ? fmt(c.at("dof").get<double>(), "%.0f")
                                             : std::string("&infin;"))
      << "</td></tr>";
  }
  const auto r = calibration::round_gum(number_of(b, "value", 0.0), number_of(b, "U", 0.0));
  h << "<tr class='sum'><td class='l' colspan='6'>combined standard uncertainty u<sub>c</sub>, "
    << "effective dof (Welch-Satterthwaite)</td>" << plain_cell(b.value("combined", json()), "%.3g")
    << "<td>"
    << (b.value("dof", json()).is_number() ? fmt(b.at("dof").get<double>(), "%.0f")
                                           : std::string("&infin;"))
    << "</td></tr><tr class='sum'><td class='l' colspan='8'>k = "
    << fmt(number_of(b, "k", 2.0), "%.3f") << " (" << escape(b.value("k_basis", ""))
    << "; t: " << fmt(number_of(b, "k_t", 2.0), "%.3f")
    << "), U(95 %) = " << fmt(number_of(b, "U", 0.0), "%.3g") << ": <b>" << r.value << " &plusmn; "
    << r.uncertainty << " " << escape(b.value("unit", "")) << "</b></td></tr>";
  if (b.contains("monte_carlo")) {
    const json& m = b.at("monte_carlo");
    h << "<tr class='sum'><td class='l' colspan='8'>Monte Carlo (JCGM 101), "
      << m.value("trials", 0) << " trials: u = " << fmt(number_of(m, "u", 0.0), "%.3g")
      << ", 95 % interval [" << fmt(number_of(m, "low_95", 0.0), "%.10g") << ", "
      << fmt(number_of(m, "high_95", 0.0), "%.10g") << "]: "
      << (m.value("agrees_with_lpu", false)
              ? "agrees with the law of propagation"
              : "<span class='rejected'>disagrees with the law of propagation</span>")
      << "</td></tr>";
  }
  h << "</table>";
  return std::move(h).str();
}

// The tumble fit's output at angle theta (planar: the harmonic series).
double harmonic_model(const json& harmonics, double theta_rad) {
  double e = 0;
  const json a = harmonics.value("a", json::array()), b = harmonics.value("b", json::array());
  for (std::size_t k = 0; k < a.size(); ++k)
    if (a[k].is_number()) e += a[k].get<double>() * std::cos(double(k) * theta_rad);
  for (std::size_t k = 1; k < b.size(); ++k)
    if (b[k].is_number()) e += b[k].get<double>() * std::sin(double(k) * theta_rad);
  return e;
}

std::string matrix_section(const std::string& title, const json& m, const json& trusted,
                           const std::string& key) {
  std::ostringstream h;
  h << "<h3>" << title
    << (trusted.is_string() && trusted.get<std::string>() == key
            ? " <span class='trusted'>(the model to trust)</span>"
            : "")
    << "</h3><p>" << m.value("positions", 0) << " positions, residual RMS "
    << fmt(number_of(m, "residual_rms_g", 0.0), "%.3g") << " g; lack of fit: " << verdict(m)
    << ". Uncertainties: fit only (k = 1).</p><table><tr><th></th><th>offset, V</th>"
    << "<th>S x, V/g</th><th>S y, V/g</th><th>S z, V/g</th>"
    << (m.contains("k2_g_per_g2") ? "<th>K2, g/g&sup2;</th>" : "") << "</tr>";
  const json u = m.value("uncertainty", json::object());
  for (int c = 0; c < 3; ++c) {
    h << "<tr><th>u_"
      << "xyz"[c] << "</th>"
      << budget_cell(m["offset_v"][c], u.value("offset_v", json::array({0, 0, 0}))[c], json());
    for (int k = 0; k < 3; ++k)
      h << budget_cell(m["sensitivity_v_per_g"][c][k],
                       u.value("sensitivity_v_per_g", json::array())[c][k], json());
    if (m.contains("k2_g_per_g2"))
      h << budget_cell(m["k2_g_per_g2"][c], u.value("k2_g_per_g2", json::array({0, 0, 0}))[c],
                       json());
    h << "</tr>";
  }
  h << "</table>";
  if (m.contains("second_order") && !m.at("second_order").empty()) {
    h << "<p>Second-order terms: ";
    bool first = true;
    for (const json& t : m.at("second_order")) {
      const auto r = calibration::round_gum(number_of(t, "coefficient_v_per_g2", 0.0),
                                            number_of(t, "uncertainty_v_per_g2", 0.0));
      h << (first ? "" : "; ") << escape(t.value("channel", "")) << ": "
        << escape(t.value("term", "")) << " " << r.value << " (u " << r.uncertainty
        << ") V/g&sup2;";
      first = false;
    }
    h << ".</p>";
  }
  const json outliers = m.value("outliers", json::array());
  if (!outliers.empty()) {
    h << "<p class='rejected'>Flagged outliers (kept in the fit):";
    for (const json& o : outliers)
      h << " position " << o.value("position", 0) << " " << escape(o.value("channel", "")) << " "
        << fmt(number_of(o, "residual_v", 0.0) * 1e6, "%.0f") << " uV;";
    h << "</p>";
  }
  return std::move(h).str();
}

// The meters' settings the report shows (every meter is configured alike).
struct MeterConditions {
  double nplc = 10, mains_hz = 50, integration_s = 0.2;
  std::string range_v, samples_per_position, autozero, trigger_delay_s, time_scale;
};

MeterConditions meter_conditions(const ReportData& data, const json& meter, const json& bench) {
  MeterConditions c;
  if (data.bench && !data.bench->meters.empty()) {
    const records::MeterSetup& m = data.bench->meters.front();
    c.nplc = m.nplc;
    c.mains_hz = data.bench->mains_frequency_hz;
    c.integration_s = m.integration_s > 0 ? m.integration_s : m.nplc / c.mains_hz;
    c.range_v = m.range_v ? fmt(*m.range_v) : "auto";
    c.samples_per_position = std::to_string(m.samples_per_position);
    c.autozero = m.autozero;
    c.trigger_delay_s = m.trigger_delay_s ? fmt(*m.trigger_delay_s) + " s" : "auto";
    if (data.bench->time_scale) c.time_scale = fmt(*data.bench->time_scale);
    return c;
  }
  c.nplc = number_of(meter, "nplc", 10.0);
  c.mains_hz = number_of(bench, "mains_frequency_hz", 50.0);
  c.integration_s = c.nplc / c.mains_hz;
  c.range_v = text_of(meter, "range_v");
  c.samples_per_position = text_of(meter, "samples_per_position");
  c.autozero = text_of(meter, "autozero");
  c.trigger_delay_s = text_of(meter, "trigger_delay_s");
  if (bench.contains("time_scale")) c.time_scale = text_of(bench, "time_scale");
  return c;
}

// The paper's Tables 1 (additive constants) and 2 (multiplicative constants) per axis, beside
// what the better models give for the same quantity: the tumble model's 0 g output K1 K0 and
// K1 (with U), the three-axis models' offset and diagonal sensitivity (u, fit only), the norm
// model's bias and scale; and the values Smelko et al. publish for their own sensor.
std::string paper_tables(const json& cal) {
  const json& axes = member(cal, "axes", empty_object);
  const json matrix = cal.value("matrix", json()), extended = cal.value("matrix_extended", json());
  const json norm = cal.value("norm", json());
  const double published[2][3] = {{8.58, 8.47, 8.65}, {1.58, 1.62, 1.66}};
  std::ostringstream h;
  for (int table = 0; table < 2; ++table) {
    const bool additive = table == 0;
    h << "<table><caption>Table " << table + 1 << ": "
      << (additive ? "additive constant (output at 0 g), V" : "multiplicative constant, V/g")
      << "</caption><tr><th>axis</th><th>paper's method (eq. " << (additive ? 3 : 6)
      << ")</th><th>tumble model</th><th>linear matrix model</th><th>matrix model, second "
         "order</th><th>gravity-norm model</th><th>Smelko et al., their sensor</th></tr>";
    for (int c = 0; c < 3; ++c) {
      const std::string name(1, char('X' + c));
      const json& a = member(axes, name.c_str(), empty_object);
      const json& paper = member(a, "paper", empty_object);
      const json& t = member(a, "tumble", empty_object);
      const json& b = member(t, "uncertainty_budget", empty_object);
      const char* key = additive ? "bias_v" : "scale_factor_v_per_g";
      const auto item = [](const json& j, int i) {
        return j.is_array() && std::size_t(i) < j.size() ? j[std::size_t(i)] : json();
      };
      const auto matrix_cell = [&](const json& m) {
        if (!m.is_object()) return std::string("<td>&ndash;</td>");
        const json u = m.value("uncertainty", json::object());
        return additive
                   ? budget_cell(item(m.value("offset_v", json()), c),
                                 item(u.value("offset_v", json()), c), json())
                   : budget_cell(item(item(m.value("sensitivity_v_per_g", json()), c), c),
                                 item(item(u.value("sensitivity_v_per_g", json()), c), c), json());
      };
      h << "<tr><th>" << name << "</th>"
        << plain_cell(paper.value(additive ? "additive_v" : "multiplicative_v_per_g", json()),
                      "%.5f")
        << (t.empty() ? std::string("<td>&ndash;</td>")
                      : budget_cell(t.value(key, json()),
                                    t.value("uncertainty", json::object()).value(key, json()),
                                    b.value(key, json())))
        << matrix_cell(matrix) << matrix_cell(extended)
        << (norm.is_object()
                ? plain_cell(item(norm.value(additive ? "bias" : "scale_per_g", json()), c), "%.6f")
                : std::string("<td>&ndash;</td>"))
        << "<td>" << fmt(published[table][c], "%.2f") << "</td></tr>";
    }
    h << "</table>";
  }
  h << "<p>The paper's additive constant (eq. 3, the mean over a turn) contains K1 K2 / 2 and is "
       "not the output at 0 g; its multiplicative constant (eq. 6, half the peak-to-peak) is "
       "biased by misalignment and K3. The tumble model separates those terms.</p>";
  return std::move(h).str();
}

// Every number of calibration.json by its JSON pointer, %.10g: the annex that makes the page a
// complete record of the calibration (the tables above round as GUM 7.2.6).
void annex_row(std::ostream& out, const std::string& pointer, double value) {
  out << "<tr><td class='l'>" << escape(pointer) << "</td><td>" << fmt(value, "%.10g")
      << "</td></tr>";
}

void flatten_numbers(const json& j, const std::string& pointer, std::ostream& out) {
  if (j.is_object()) {
    for (const auto& [key, value] : j.items()) flatten_numbers(value, pointer + "/" + key, out);
  } else if (j.is_array()) {
    for (std::size_t i = 0; i < j.size(); ++i)
      flatten_numbers(j[i], pointer + "/" + std::to_string(i), out);
  } else if (j.is_number()) {
    annex_row(out, pointer, j.get<double>());
  }
}

// ---- Noise ------------------------------------------------------------------------------

// The sample period of a 34401A reading: the integration time, twice with autozero on (it
// measures the zero between readings), plus the automatic trigger delay (1.5 ms at NPLC >= 1,
// 1 ms below; User's Guide ch. 3); a declared delay replaces it.
double sample_period_s(double integration_s, double nplc, const json& meter) {
  const bool autozero = text_of(meter, "autozero") != "off";
  const json delay = meter.value("trigger_delay_s", json());
  const double d = delay.is_number() ? delay.get<double>() : (nplc >= 1 ? 0.0015 : 0.001);
  return integration_s * (autozero ? 2.0 : 1.0) + d;
}

// Welch's averaged periodogram (Hann window, half-overlapping segments of 2^k <= n/4 samples)
// as an amplitude spectral density. Scaled by T / tau0 so that white noise reads as the density
// n = sigma sqrt(2 T) the sensor model and the table use (the converter's bandwidth 1/(2T)).
std::pair<std::vector<double>, std::vector<double>> noise_density_curve(
    const std::vector<double>& v, double tau0_s, double integration_s) {
  std::size_t segment = 8;
  while (segment * 8 <= v.size() && segment < 256) segment *= 2;
  std::vector<double> f, asd;
  if (v.size() < 16) return {f, asd};
  const double mean = calibration::mean_of(v);
  std::vector<double> window(segment), psd(segment / 2 + 1, 0.0);
  double w2 = 0;
  for (std::size_t i = 0; i < segment; ++i) {
    window[i] = 0.5 - 0.5 * std::cos(2 * std::numbers::pi * double(i) / double(segment));
    w2 += window[i] * window[i];
  }
  std::size_t segments = 0;
  for (std::size_t start = 0; start + segment <= v.size(); start += segment / 2, ++segments)
    for (std::size_t k = 0; k < psd.size(); ++k) {
      double re = 0, im = 0;
      for (std::size_t i = 0; i < segment; ++i) {
        const double x = (v[start + i] - mean) * window[i];
        const double a = 2 * std::numbers::pi * double(k * i) / double(segment);
        re += x * std::cos(a);
        im -= x * std::sin(a);
      }
      psd[k] += (re * re + im * im);
    }
  for (std::size_t k = 1; k < psd.size(); ++k) {  // one-sided, V^2/Hz; the DC bin left out
    const double one_sided =
        (k == psd.size() - 1 ? 1.0 : 2.0) * psd[k] * tau0_s / (w2 * double(segments));
    f.push_back(double(k) / (double(segment) * tau0_s));
    asd.push_back(std::sqrt(one_sided * integration_s / tau0_s));
  }
  return {f, asd};
}

// What the meter alone leaves on one reading, from its specifications at the run's range and
// NPLC: the "additional noise error" (a bound, rectangular) and the quantization of its
// resolution (q / sqrt(12)).
struct MeterFloor {
  double range_v = 0, nplc = 0, floor_v = 0;
  bool known = false;
};
MeterFloor meter_floor(const json& meter, double mean_v) {
  MeterFloor m;
  m.nplc = number_of(meter, "nplc", 10.0);
  const json range = meter.value("range_v", json());
  m.range_v = range.is_number() ? range.get<double>() : autorange_v(std::fabs(mean_v));
  try {
    const double adder = calibration::hp34401a_noise_adder_v(m.range_v, m.nplc);
    const double q = calibration::hp34401a_resolution_v(m.range_v, m.nplc);
    m.floor_v = std::hypot(adder / std::sqrt(3.0), q / std::sqrt(12.0));
    m.known = true;
  } catch (const std::exception&) {
  }
  return m;
}

// The noise of every dwell position, per channel: RMS, referred to the input where the run's
// sweeps give the channel's sensitivity, noise density, Allan deviation, beside the meter's own
// floor; the measured SNR gain of the summed multisensor over its single-element reference
// (ref_x..) per axis with its 95 % interval beside 10 log10 N; the curves per channel.
std::string noise_section(const json& run, const ReportData& data) {
  const json seq = run.value("sequence", json::object());
  const json meter = seq.value("meter", json::object());
  const json bench = run.value("bench", json::object());
  const double nplc = number_of(meter, "nplc", 10.0);
  const double mains = number_of(bench, "mains_frequency_hz", 50.0);
  const double integration_s = nplc / mains;
  const double tau0_s = sample_period_s(integration_s, nplc, meter);
  const json ms = bench.value("simulation", json::object()).value("multisensor", json());
  const bool declared_n = ms.is_object();
  const std::size_t elements = declared_n ? ms.value("elements", std::size_t{9}) : 9;

  std::ostringstream table, gains, figures;
  bool any_dwell = false, any_gain = false;
  const char* colours[] = {"#1f5fa8", "#d07000"};
  for (const records::Reading& r : data.dwell_readings) {
    const std::string position = std::to_string(r.position);
    // Per axis: the summed channel u_c and its reference ref_c, if read.
    for (int axis = 0; axis < 3; ++axis) {
      const std::string c(1, char('x' + axis));
      std::vector<std::string> names;
      std::map<std::string, const std::vector<double>*> samples;
      const std::optional<records::ChannelSamples>* read[] = {
          &r.channels[std::size_t(axis)], &r.reference_channels[std::size_t(axis)]};
      for (int k = 0; k < 2; ++k)
        if (*read[k] && (*read[k])->samples_v.size() >= 2) {
          const std::string n = (k == 0 ? "u_" : "ref_") + c;
          names.push_back(n);
          samples[n] = &(*read[k])->samples_v;
        }
      if (names.empty()) continue;
      any_dwell = true;
      std::vector<Series> adev, asd;
      std::map<std::string, std::optional<double>> k;
      for (std::size_t i = 0; i < names.size(); ++i) {
        const std::string& name = names[i];
        const std::vector<double>& v = *samples.at(name);
        const double rms = calibration::sample_std_dev_of(v);
        const auto swept = data.swept.find(name);
        k[name] = swept == data.swept.end() ? std::nullopt : swept->second.slope();
        const MeterFloor floor = meter_floor(meter, calibration::mean_of(v));
        const std::optional<double> kk = k[name];
        table << "<tr><td>" << escape(position) << "</td><td class='l'>" << escape(name)
              << (name[0] == 'r' ? " (one element)" : "") << "</td><td>" << v.size() << "</td><td>"
              << fmt(calibration::mean_of(v), "%.6f") << "</td><td>" << fmt(rms, "%.3g")
              << "</td><td>" << (kk ? fmt(*kk, "%.4f") : std::string("&ndash;")) << "</td><td>"
              << (kk ? fmt(rms / std::fabs(*kk) * 1e6, "%.3g") : std::string("&ndash;"))
              << "</td><td>"
              << (kk ? fmt(calibration::noise_density_from_rms(rms / std::fabs(*kk),
                                                               integration_s) *
                               1e6,
                           "%.3g")
                     : fmt(calibration::noise_density_from_rms(rms, integration_s), "%.3g") + " V")
              << "</td><td>" << fmt(calibration::overlapping_allan_deviation(v, tau0_s, 1), "%.3g")
              << "</td><td>"
              << (floor.known ? fmt(floor.floor_v, "%.2g") + " <small>(" + fmt(floor.range_v) +
                                    " V, NPLC " + fmt(floor.nplc) + ")</small>"
                              : std::string("&ndash;"))
              << "</td><td class='l'>"
              << (floor.known && rms < 3 * floor.floor_v
                      ? std::string("<span class='rejected'>meter-limited</span>")
                  : floor.known ? "sensor (" + fmt(rms / floor.floor_v, "%.0f") + "&times; floor)"
                                : std::string())
              << "</td></tr>";
        const double scale = kk ? 1 / std::fabs(*kk) : 1.0;
        Series line, points;
        line.kind = "line";
        line.colour = points.colour = colours[i];
        for (const auto& p : calibration::overlapping_allan_curve(v, tau0_s)) {
          line.x.push_back(p.tau_s);
          line.y.push_back(p.deviation * scale);
        }
        points.x = line.x;
        points.y = line.y;
        adev.push_back(line);
        adev.push_back(points);
        auto [freq, density] = noise_density_curve(v, tau0_s, integration_s);
        Series d;
        d.kind = "line";
        d.colour = colours[i];
        d.x = freq;
        for (double y : density) d.y.push_back(y * scale);
        asd.push_back(d);
      }
      const bool in_g = std::all_of(names.begin(), names.end(),
                                    [&](const std::string& n) { return k[n].has_value(); });
      PlotOptions o;
      o.log_x = o.log_y = true;
      o.title = "Allan deviation, position " + position + ", " + c +
                (names.size() > 1 ? " (blue sum, orange one element)" : "");
      o.x_label = "tau (s)";
      o.y_label = in_g ? "overlapping ADEV (g)" : "overlapping ADEV (V)";
      figures << svg_plot(o, adev);
      o.title = "Noise density, position " + position + ", " + c +
                (names.size() > 1 ? " (blue sum, orange one element)" : "");
      o.x_label = "frequency (Hz)";
      o.y_label = in_g ? "density (g/sqrt(Hz))" : "density (V/sqrt(Hz))";
      figures << svg_plot(o, asd);

      if (names.size() == 2) {
        const std::vector<double>& sum = *samples.at(names[0]);
        const std::vector<double>& single = *samples.at(names[1]);
        any_gain = true;
        gains << "<tr><td>" << escape(position) << "</td><th>" << char('X' + axis) << "</th>";
        if (!in_g) {
          gains << "<td colspan='5' class='l'>not measured: the run has no sweep of "
                << escape(names[0]) << " and " << escape(names[1])
                << " to refer their noise to the input (the element's gain differs from the "
                   "sum's)</td></tr>";
          continue;
        }
        try {
          const auto g =
              calibration::measured_snr_gain(sum, *k[names[0]], single, *k[names[1]], elements);
          gains << "<td>" << fmt(g.gain_db, "%.2f") << "</td><td>[" << fmt(g.low_db, "%.2f") << ", "
                << fmt(g.high_db, "%.2f") << "]</td><td>" << fmt(g.expected_db, "%.2f")
                << " <small>(N = " << elements << (declared_n ? "" : ", the paper's; not declared")
                << ")</small></td><td>" << g.sum_readings << " / " << g.single_readings
                << "</td><td class='l'>"
                << (g.expected_inside ? std::string("consistent with independent elements")
                                      : std::string("<span class='rejected'>") +
                                            (g.gain_db < g.expected_db ? "below" : "above") +
                                            " 10 log<sub>10</sub> N: the elements' noise is not "
                                            "independent and equal</span>")
                << "</td></tr>";
        } catch (const std::exception& e) {
          gains << "<td colspan='5' class='l'>not measured: " << escape(e.what()) << "</td></tr>";
        }
      }
    }
  }
  if (!any_dwell) return "";
  std::ostringstream h;
  h << "<h2>Noise</h2><p>Dwell positions at rest. Integration time T = " << fmt(integration_s)
    << " s (NPLC " << fmt(nplc) << " at " << fmt(mains)
    << " Hz), sample period &tau;0 = " << fmt(tau0_s, "%.4g")
    << " s. Noise referred to the input with the channel's sensitivity from this run's sweeps "
       "(least squares on the specific force); density n = &sigma; &radic;(2T). The meter's floor "
       "is "
       "its specification at the run's range and NPLC: the additional noise error (a bound, "
       "/&radic;3) with the quantization of its resolution (/&radic;12); a channel within 3&times; "
       "of it is meter-limited.</p><table><tr><th>position</th><th>channel</th><th>readings</th>"
       "<th>mean, V</th><th>RMS noise, V</th><th>sensitivity, V/g</th><th>RMS, &micro;g</th>"
       "<th>density, &micro;g/&radic;Hz</th><th>ADEV at &tau;0, V</th><th>meter floor, V</th>"
       "<th>set by</th></tr>"
    << table.str() << "</table>";
  h << "<h3>SNR gain of the summed multisensor</h3>";
  if (any_gain)
    h << "<p>Measured gain: the ratio of the element's input-referred noise variance to the "
         "sum's, in dB; the 95 % interval from the F distribution of the ratio of sample "
         "variances (white noise, n &minus; 1 degrees of freedom each).</p><table><tr>"
         "<th>position</th><th>axis</th><th>measured gain, dB</th><th>95 % interval, dB</th>"
         "<th>10 log<sub>10</sub> N, dB</th><th>readings (sum / element)</th><th>verdict</th></tr>"
      << gains.str() << "</table>";
  else
    h << "<p>Theoretical gain of " << elements
      << " summed sensors: " << fmt(calibration::summed_sensors_snr_gain_db(elements), "%.2f")
      << " dB (the paper reports 11.87 to 13.56 dB). A measured gain needs a single-sensor "
         "reference channel (a meter on ref_x, ref_y or ref_z) read in the same dwell.</p>";
  h << "<div class='figs'>" << figures.str() << "</div>";
  return std::move(h).str();
}

}  // namespace

// A tumble's per-position series, as the figures plot them.
struct ResidualSeries {
  std::vector<double> angle_deg, output_v, residual_v;
};

// Where the report reads the calibration from: a tree, or the text with a tree of it that leaves
// out the residuals (the figures' series and the annex are then walks over the text).
struct CalibrationSource {
  const json* tree = nullptr;
  std::function<ResidualSeries(const std::string& axis, const json& tumble)> residuals_of;
  std::function<void(std::ostream&)> annex;
};

void write_report(std::ostream& h, const json& run, const TextSource& csv,
                  const CalibrationSource& source, const ReportData& data) {
  const json* calibration = source.tree;
  const json seq = run.value("sequence", json::object());
  const json meta = seq.value("metadata", json::object());
  const json meter = seq.value("meter", json::object());
  const json bench = run.value("bench", json::object());
  h << "<!DOCTYPE html><html><head><meta charset='utf-8'><title>calbench run "
    << escape(run.value("id", ""))
    << "</title><style>body{font-family:sans-serif;margin:1.5em;max-width:1100px;color:#111}"
       "table{border-collapse:collapse;margin:0.6em 0}td,th{border:1px solid #bbb;padding:2px "
       "6px;text-align:right;font-size:12px}th{background:#eee}td.l{text-align:left}"
       "caption{text-align:left;font-weight:bold;padding:3px 0}.rejected{color:#b00}"
       ".trusted{color:#060}.uncounted{color:#777}.sum td{background:#f6f6f6}"
       ".figs{display:flex;flex-wrap:wrap;gap:6px}.partial{background:#fee;padding:6px}"
       "@media print{body{margin:0;max-width:none}.figs svg{width:48%;height:auto}"
       "h2{page-break-after:avoid}table,svg{page-break-inside:avoid}details{display:none}}"
       "@page{size:A4;margin:12mm}</style></head><body>";
  h << "<h1>Calibration report: run " << escape(run.value("id", "")) << "</h1>";

  // Identification.
  h << "<h2>Identification</h2><table>"
    << "<tr><th>run</th><td class='l'>" << escape(run.value("id", "")) << "</td></tr>"
    << "<tr><th>sequence</th><td class='l'>" << escape(seq.value("name", "")) << "</td></tr>"
    << "<tr><th>sensor serial</th><td class='l'>" << escape(text_of(meta, "sensor_serial"))
    << "</td></tr><tr><th>operator</th><td class='l'>" << escape(text_of(meta, "operator"))
    << "</td></tr><tr><th>bench</th><td class='l'>" << escape(text_of(bench, "name"))
    << "</td></tr><tr><th>state</th><td class='l'>" << escape(run.value("state", ""))
    << "</td></tr><tr><th>started</th><td class='l'>" << escape(run.value("started", ""))
    << "</td></tr><tr><th>ended</th><td class='l'>" << escape(run.value("ended", ""))
    << "</td></tr><tr><th>software</th><td class='l'>" << escape(run.value("software_version", ""))
    << "</td></tr>";
  const json instruments = run.value("instruments", json::object());
  for (const auto& [name, idn] : instruments.items())
    h << "<tr><th>" << escape(name) << "</th><td class='l'>"
      << escape(idn.is_string() ? idn.get<std::string>() : idn.dump()) << "</td></tr>";
  h << "</table>";

  // Measurement conditions: as the journal's start (or resumed) record says the meters were
  // configured; a journal written before the records library has none, and the sequence and
  // bench in run.json stand in.
  const MeterConditions conditions = meter_conditions(data, meter, bench);
  const double nplc = conditions.nplc;
  const double mains = conditions.mains_hz;
  const double integration_s = conditions.integration_s;
  h << "<h2>Measurement conditions</h2><table>"
    << "<tr><th>meter range</th><td class='l'>" << escape(conditions.range_v)
    << " V</td></tr><tr><th>integration</th><td class='l'>NPLC " << fmt(nplc) << " at "
    << fmt(mains) << " Hz mains (" << fmt(integration_s) << " s)</td></tr>"
    << "<tr><th>samples per position</th><td class='l'>" << escape(conditions.samples_per_position)
    << "</td></tr>"
    << "<tr><th>autozero</th><td class='l'>" << escape(conditions.autozero)
    << "</td></tr><tr><th>trigger delay</th><td class='l'>" << escape(conditions.trigger_delay_s)
    << "</td></tr>"
    << "<tr><th>temperature</th><td class='l'>"
    << (meta.contains("temperature_c") ? escape(text_of(meta, "temperature_c")) + " &deg;C"
                                       : std::string("not recorded"))
    << "</td></tr>";
  {
    const json inputs = bench.value("uncertainty_inputs", json());
    h << "<tr><th>uncertainty inputs</th><td class='l'>"
      << (inputs.is_object()
              ? "declared in the bench config (uncertainty_inputs): " + escape(inputs.dump())
              : std::string("not declared in the bench config: the 34401A's "
                            "1-year specifications, standard gravity"))
      << "</td></tr>";
  }
  if (!conditions.time_scale.empty())
    h << "<tr><th>bench</th><td class='l'>simulated (time scale " << escape(conditions.time_scale)
      << ")</td></tr>";
  if (!text_of(meta, "notes").empty())
    h << "<tr><th>notes</th><td class='l'>" << escape(text_of(meta, "notes")) << "</td></tr>";
  h << "</table>";

  h << "<h2>Method</h2><p>Multiposition (tumble) test after Smelko et al.: each axis is turned "
       "through gravity; the paper's constants (eq. 3 mean, eq. 6 half peak-to-peak) are shown "
       "beside the IEEE 1293 tumble model fitted by harmonic least squares, the three-axis "
       "matrix models (12 parameters, and with the second-order terms) and the gravity-norm "
       "model. Uncertainties after the GUM (JCGM 100) with a Monte Carlo check (JCGM 101); "
       "values are rounded as GUM 7.2.6 (U to two significant digits). A model whose residuals "
       "exceed what the noise explains is marked rejected (lack-of-fit test, p &lt; 0.01); "
       "positions with a residual over 4 &sigma; are flagged and kept.</p>";

  const bool any_sweep = data.any_sweep;

  if (!calibration) {
    if (run.value("state", "") == "completed" && !any_sweep)
      h << "<p>This run has no sweep: it measured dwell positions only (see Noise).</p>";
    else
      h << "<p>No calibration yet: no sweep has completed.</p>";
  } else {
    const json& cal = *calibration;
    const json& axes = member(cal, "axes", empty_object);
    if (cal.value("partial", false))
      h << "<p class='partial'><strong>partial: " << cal.value("positions_used", 0) << " of "
        << cal.value("positions_planned", 0)
        << " positions</strong> (the run did not complete its plan)</p>";
    if (cal.contains("not_computed") && cal.at("not_computed").is_array()) {
      h << "<ul class='not-computed'>";
      for (const auto& n : cal.at("not_computed"))
        h << "<li>not computed: " << escape(n.value("method", "")) << ": "
          << escape(n.value("reason", "")) << "</li>";
      h << "</ul>";
    }

    // Results per axis.
    h << "<h2>Results</h2><p>Values &plusmn; expanded uncertainty U (95 %, coverage factor k); "
         "g is the local gravity";
    for (const auto& [axis, a] : axes.items()) {
      const json& b = member(member(a, "tumble", empty_object), "uncertainty_budget", empty_object);
      if (b.contains("local_gravity_m_s2")) {
        h << ", " << fmt(b.at("local_gravity_m_s2").get<double>(), "%.7g") << " m/s&sup2; ("
          << escape(b.value("gravity_source", "")) << ")";
        break;
      }
    }
    h << ".</p><table><tr><th>axis</th><th>additive (eq. 3), V</th><th>multiplicative (eq. 6), "
         "V/g</th><th>scale factor K1, V/g</th><th>K1, V/(m/s&sup2;)</th><th>bias K1&middot;K0, "
         "V</th><th>K0, g</th><th>K2, g/g&sup2;</th><th>K3, g/g&sup3;</th><th>d_p, rad</th>"
         "<th>d_o, rad</th><th>K_ip, g/g&sup2;</th><th>residual RMS, V</th><th>lack of fit</th>"
         "</tr>";
    for (const auto& [axis, a] : axes.items()) {
      const json& paper = member(a, "paper", empty_object);
      const json& t = member(a, "tumble", empty_object);
      const json& u = member(t, "uncertainty", empty_object);
      const json& b = member(t, "uncertainty_budget", empty_object);
      const auto cell = [&](const char* key) {
        return budget_cell(t.value(key, json()), u.value(key, json()), b.value(key, json()));
      };
      const json si = b.value("scale_factor_v_per_m_s2", json::object());
      h << "<tr><th>" << escape(axis) << "</th>"
        << plain_cell(paper.value("additive_v", json()), "%.5f")
        << plain_cell(paper.value("multiplicative_v_per_g", json()), "%.5f")
        << cell("scale_factor_v_per_g")
        << (si.contains("value") ? budget_cell(si.at("value"), json(), si) : "<td>&ndash;</td>")
        << cell("bias_v") << cell("bias_g") << cell("k2_g_per_g2") << cell("k3_g_per_g3")
        << cell("misalignment_p_rad") << cell("misalignment_o_rad")
        << cell("cross_coupling_ip_g_per_g2")
        << plain_cell(t.value("residual_rms_v", json()), "%.3g") << "<td>"
        << (t.empty() ? "&ndash;" : verdict(t)) << "</td></tr>";
    }
    h << "</table>";
    for (const auto& [axis, a] : axes.items()) {
      const json& t = member(a, "tumble", empty_object);
      if (t.contains("pendulous_direction") && t.at("pendulous_direction").is_array()) {
        const json& d = t.at("pendulous_direction");
        h << "<p>Axis " << escape(axis) << ": pendulous direction ("
          << fmt(d[0].get<double>(), "%.3f") << ", " << fmt(d[1].get<double>(), "%.3f") << ", "
          << fmt(d[2].get<double>(), "%.3f") << "); " << t.value("positions", 0)
          << " positions, harmonics up to " << t.value("harmonics_resolved", 0) << ", "
          << t.value("degrees_of_freedom", 0) << " dof.</p>";
      }
    }

    if (!axes.empty())
      h << "<h2>The paper's Tables 1 and 2 beside the models</h2>" << paper_tables(cal);

    // Budgets.
    bool any_budget = false;
    std::ostringstream budgets;
    for (const auto& [axis, a] : axes.items()) {
      const json& b = member(member(a, "tumble", empty_object), "uncertainty_budget", empty_object);
      for (const auto& [key, pb] : b.items()) {
        if (!pb.is_object()) continue;
        any_budget = true;
        budgets << budget_table(axis, key, pb);
      }
    }
    if (any_budget) h << "<h2>Uncertainty budgets</h2>" << budgets.str();

    if (cal.contains("matrix") || cal.contains("matrix_extended")) {
      const json trust = cal.value("three_axis_model", json::object());
      h << "<h2>Three-axis models</h2><p>Verdict: "
        << (trust.value("trusted", json()).is_string()
                ? "trust <b>" + escape(trust.at("trusted").get<std::string>()) + "</b>: "
                : std::string("<span class='rejected'>no model to trust</span>: "))
        << escape(trust.value("reason", "")) << ".</p>";
      if (cal.contains("matrix"))
        h << matrix_section("Three-axis linear model (12 parameters)", cal.at("matrix"),
                            trust.value("trusted", json()), "matrix");
      if (cal.contains("matrix_extended"))
        h << matrix_section("Three-axis model with second-order terms", cal.at("matrix_extended"),
                            trust.value("trusted", json()), "matrix_extended");
    }
    if (cal.contains("norm")) {
      const json& n = cal.at("norm");
      const json mis = n.value("misalignment_rad", json::object());
      h << "<h2>Gravity-norm model (9 parameters)</h2><p>residual RMS "
        << fmt(number_of(n, "residual_rms_g", 0.0), "%.3g") << " g over " << n.value("positions", 0)
        << " positions, " << n.value("iterations", 0)
        << " iterations (no uncertainties: the model ignores the platform angles)</p><table><tr>"
           "<th></th><th>x</th><th>y</th><th>z</th></tr><tr><th>bias, V</th>";
      for (int c = 0; c < 3; ++c) h << plain_cell(n["bias"][c], "%.6f");
      h << "</tr><tr><th>scale, V/g</th>";
      for (int c = 0; c < 3; ++c) h << plain_cell(n["scale_per_g"][c], "%.6f");
      h << "</tr></table><p>misalignment yz " << fmt(number_of(mis, "yz", 0.0), "%.3e") << ", zy "
        << fmt(number_of(mis, "zy", 0.0), "%.3e") << ", zx "
        << fmt(number_of(mis, "zx", 0.0), "%.3e") << " rad</p>";
    }

    // Figures.
    for (const auto& [axis, a] : axes.items()) {
      if (!a.contains("tumble")) continue;
      const json& t = a["tumble"];
      const ResidualSeries residuals = source.residuals_of(axis, t);
      const std::vector<double>& x = residuals.angle_deg;
      const std::vector<double>& u = residuals.output_v;
      std::vector<double> r;
      r.reserve(residuals.residual_v.size());
      for (const double v : residuals.residual_v) r.push_back(v * 1e6);
      const bool has_paper = a.contains("paper");
      const double add =
          has_paper ? number_of(a["paper"], "additive_v", 0.0) : number_of(t, "bias_v", 0.0);
      const double c = has_paper ? number_of(a["paper"], "multiplicative_v_per_g", 1.0)
                                 : number_of(t, "scale_factor_v_per_g", 1.0);
      std::vector<double> corrected, in_g, paper_residual;
      for (std::size_t i = 0; i < u.size(); ++i) {
        corrected.push_back(u[i] - add);
        in_g.push_back((u[i] - add) / c);
        paper_residual.push_back((u[i] - (add + c * std::cos(x[i] * std::numbers::pi / 180.0))) *
                                 1e6);
      }
      Series curve, curve_corrected, curve_g;
      curve.kind = curve_corrected.kind = curve_g.kind = "line";
      curve.colour = curve_corrected.colour = curve_g.colour = "#d07000";
      const json harmonics = t.value("harmonics_v", json::object());
      for (int k = 0; k <= 360; k += 2) {
        const double e = harmonic_model(harmonics, k * std::numbers::pi / 180.0);
        curve.x.push_back(k);
        curve.y.push_back(e);
        curve_corrected.x.push_back(k);
        curve_corrected.y.push_back(e - add);
        curve_g.x.push_back(k);
        curve_g.y.push_back((e - add) / c);
      }
      Series flagged;
      flagged.kind = "flagged";
      for (const json& o : member(t, "outliers", empty_array)) {
        if (!o.value("angle_deg", json()).is_number()) continue;
        const double angle = o.at("angle_deg").get<double>();
        for (std::size_t i = 0; i < x.size(); ++i)
          if (std::fabs(x[i] - angle) < 1e-6) {
            flagged.x.push_back(x[i]);
            flagged.y.push_back(r[i]);
          }
      }
      const std::pair<double, double> turn{0.0, 360.0};
      const auto opts = [&](const std::string& title, const std::string& y, bool zero) {
        PlotOptions o;
        o.title = "Axis " + axis + ": " + title;
        o.x_label = "tumble angle (deg)";
        o.y_label = y;
        o.zero_line = zero;
        o.x_range = turn;
        return o;
      };
      h << "<h2>Axis " << escape(axis) << "</h2><div class='figs'>"
        << svg_plot(opts("output against angle (fit in orange)", "U (V)", false),
                    {Series{x, u}, curve})
        << svg_plot(opts("corrected for the additive error", "U - U_add (V)", false),
                    {Series{x, corrected}, curve_corrected})
        << svg_plot(opts("corrected for both (eq. 7)", "a (g)", false), {Series{x, in_g}, curve_g});
      if (has_paper)
        h << svg_plot(opts("residuals of the paper's method", "U - (U_add + c cos) (uV)", true),
                      {Series{x, paper_residual}});
      h << svg_plot(opts("tumble fit residuals (outliers ringed)", "residual (uV)", true),
                    {Series{x, r}, flagged})
        << "</div>";
    }
  }

  h << noise_section(run, data);
  if (calibration) {
    h << "<h2>Annex: every figure of calibration.json</h2><details class='annex'><summary>by "
         "JSON pointer, 10 significant digits</summary><table><tr><th>pointer</th><th>value</th>"
         "</tr>";
    source.annex(h);
    h << "</table></details>";
  }
  h << "<h2>Readings</h2><details><summary>readings.csv</summary><pre>";
  csv([&](std::string_view piece) { write_escaped(h, piece); });
  h << "</pre></details></body></html>\n";
}

void write_report_html(std::ostream& h, const json& run, const TextSource& csv,
                       const json* calibration, const ReportData& data) {
  CalibrationSource source;
  source.tree = calibration;
  source.residuals_of = [](const std::string&, const json& tumble) {
    ResidualSeries s;
    for (const auto& p : member(tumble, "residuals", empty_array)) {
      s.angle_deg.push_back(number_of(p, "angle_deg", 0.0));
      s.output_v.push_back(number_of(p, "output_v", 0.0));
      s.residual_v.push_back(number_of(p, "residual_v", 0.0));
    }
    return s;
  };
  source.annex = [&](std::ostream& out) {
    if (calibration) flatten_numbers(*calibration, "", out);
  };
  write_report(h, run, csv, source, data);
}

void write_report_html(std::ostream& h, const json& run, const TextSource& csv,
                       const std::string* calibration_text, const ReportData& data) {
  if (!calibration_text)
    return write_report_html(h, run, csv, static_cast<const json*>(nullptr), data);
  const json summary = jsonio::parse_without(*calibration_text, "residuals");
  // The tumbles' series in one walk: /axes/A/tumble/residuals/N/field.
  std::map<std::string, ResidualSeries> series;
  constexpr std::string_view axes = "/axes/", tumble = "/tumble/residuals/";
  jsonio::for_each_number(*calibration_text, [&](const std::string& pointer, double value) {
    if (pointer.compare(0, axes.size(), axes) != 0) return;
    const std::size_t axis_end = pointer.find('/', axes.size());
    if (axis_end == std::string::npos || pointer.compare(axis_end, tumble.size(), tumble) != 0)
      return;
    const std::size_t field = pointer.rfind('/');
    ResidualSeries& s = series[pointer.substr(axes.size(), axis_end - axes.size())];
    const std::string_view name = std::string_view(pointer).substr(field + 1);
    if (name == "angle_deg")
      s.angle_deg.push_back(value);
    else if (name == "output_v")
      s.output_v.push_back(value);
    else if (name == "residual_v")
      s.residual_v.push_back(value);
  });
  CalibrationSource source;
  source.tree = summary.is_discarded() ? nullptr : &summary;
  source.residuals_of = [&](const std::string& axis, const json&) {
    const auto it = series.find(axis);
    return it == series.end() ? ResidualSeries{} : it->second;
  };
  source.annex = [&](std::ostream& out) {
    jsonio::for_each_number(*calibration_text, [&](const std::string& pointer, double value) {
      annex_row(out, pointer, value);
    });
  };
  write_report(h, run, csv, source, data);
}

std::string report_html(const json& run, const std::string& csv_text,
                        const std::optional<json>& calibration, const ReportData& data) {
  std::ostringstream h;
  write_report_html(
      h, run, [&](const TextSink& sink) { sink(csv_text); }, calibration ? &*calibration : nullptr,
      data);
  return std::move(h).str();
}

}  // namespace calbench::daemon
