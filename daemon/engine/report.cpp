// report.html: the paper's three figures per axis plus the tumble residuals, as inline SVG.
#include <algorithm>
#include <cmath>
#include <sstream>

#include "calbench/calibration/noise.hpp"
#include "run_files.hpp"

namespace calbench::daemon {
namespace {

using nlohmann::json;

std::string escape(const std::string& s) {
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
      default:
        out += c;
    }
  }
  return out;
}

std::string fmt(double v, const char* pattern = "%.6g") {
  char b[48];
  std::snprintf(b, sizeof b, pattern, v);
  return b;
}

// A scatter plot of y against x (degrees on x), 360 x 220 px, with axis labels and ticks.
std::string svg_plot(const std::string& title, const std::string& y_label,
                     const std::vector<double>& x, const std::vector<double>& y) {
  const double w = 360, h = 220, left = 62, right = 10, top = 24, bottom = 34;
  if (x.empty()) return "";
  double y_lo = *std::min_element(y.begin(), y.end()), y_hi = *std::max_element(y.begin(), y.end());
  if (y_hi - y_lo < 1e-15) {
    y_lo -= 1;
    y_hi += 1;
  }
  const double pad = 0.08 * (y_hi - y_lo);
  y_lo -= pad;
  y_hi += pad;
  const auto px = [&](double v) { return left + (v / 360.0) * (w - left - right); };
  const auto py = [&](double v) {
    return top + (1 - (v - y_lo) / (y_hi - y_lo)) * (h - top - bottom);
  };
  std::ostringstream s;
  s << "<svg xmlns='http://www.w3.org/2000/svg' width='" << w << "' height='" << h
    << "' font-size='10'>"
    << "<text x='" << w / 2 << "' y='14' text-anchor='middle' font-weight='bold'>" << escape(title)
    << "</text>"
    << "<rect x='" << left << "' y='" << top << "' width='" << w - left - right << "' height='"
    << h - top - bottom << "' fill='none' stroke='#888'/>";
  for (int t = 0; t <= 360; t += 90)
    s << "<text x='" << px(t) << "' y='" << h - bottom + 12 << "' text-anchor='middle'>" << t
      << "</text>";
  for (int k = 0; k <= 4; ++k) {
    const double v = y_lo + (y_hi - y_lo) * k / 4;
    s << "<text x='" << left - 4 << "' y='" << py(v) + 3 << "' text-anchor='end'>" << fmt(v, "%.4g")
      << "</text>";
  }
  s << "<text x='" << w / 2 << "' y='" << h - 4 << "' text-anchor='middle'>angle (deg)</text>"
    << "<text transform='translate(10," << h / 2 << ") rotate(-90)' text-anchor='middle'>"
    << escape(y_label) << "</text>";
  for (std::size_t i = 0; i < x.size(); ++i)
    s << "<circle cx='" << px(x[i]) << "' cy='" << py(y[i]) << "' r='2.2' fill='#1f5fa8'/>";
  s << "</svg>";
  return s.str();
}

std::string value_cell(const json& v, const json& u) {
  if (v.is_null()) return "<td>not determined</td>";
  std::string s = "<td>" + fmt(v.get<double>());
  if (u.is_number()) s += " &plusmn; " + fmt(u.get<double>(), "%.2g");
  return s + "</td>";
}

}  // namespace

std::string report_html(const json& run, const std::string& csv_text,
                        const std::optional<json>& calibration, const std::vector<json>& records) {
  std::ostringstream h;
  const json seq = run.value("sequence", json::object());
  const json meta = seq.value("metadata", json::object());
  h << "<!DOCTYPE html><html><head><meta charset='utf-8'><title>calbench run "
    << escape(run.value("id", ""))
    << "</title><style>body{font-family:sans-serif;margin:2em;max-width:1200px}"
       "table{border-collapse:collapse;margin:1em 0}td,th{border:1px solid #ccc;padding:3px "
       "8px;text-align:right}"
       "th{background:#eee}.figs{display:flex;flex-wrap:wrap;gap:8px}</style></head><body>";
  h << "<h1>Calibration run " << escape(run.value("id", "")) << "</h1><table>"
    << "<tr><th>sequence</th><td>" << escape(seq.value("name", "")) << "</td></tr>"
    << "<tr><th>operator</th><td>" << escape(meta.value("operator", "")) << "</td></tr>"
    << "<tr><th>sensor serial</th><td>" << escape(meta.value("sensor_serial", "")) << "</td></tr>"
    << "<tr><th>state</th><td>" << escape(run.value("state", "")) << "</td></tr>"
    << "<tr><th>started</th><td>" << escape(run.value("started", "")) << "</td></tr>"
    << "<tr><th>ended</th><td>" << escape(run.value("ended", "")) << "</td></tr>"
    << "<tr><th>software</th><td>" << escape(run.value("software_version", "")) << "</td></tr>";
  const json instruments = run.value("instruments", json::object());
  for (const auto& [name, idn] : instruments.items())
    h << "<tr><th>" << escape(name) << "</th><td>" << escape(idn.get<std::string>())
      << "</td></tr>";
  h << "</table>";

  if (!calibration) {
    h << "<p>No calibration yet: no sweep has completed.</p>";
  } else {
    const json& cal = *calibration;
    const json axes = cal.value("axes", json::object());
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
    h << "<h2>Constants: the paper's method beside the tumble fit</h2><table><tr><th>axis</th>"
         "<th>additive (eq. 3), V</th><th>bias K1&middot;K0, V</th><th>multiplicative (eq. 6), "
         "V/g</th>"
         "<th>scale factor K1, V/g</th><th>K2, g/g&sup2;</th><th>K3, g/g&sup3;</th><th>d_p, "
         "rad</th>"
         "<th>residual RMS, V</th></tr>";
    for (const auto& [axis, a] : axes.items()) {
      const json paper = a.value("paper", json::object());
      const json t = a.value("tumble", json::object());
      const json u = t.value("uncertainty", json::object());
      h << "<tr><th>" << axis << "</th>" << value_cell(paper.value("additive_v", json()), json())
        << value_cell(t.value("bias_v", json()), u.value("bias_v", json()))
        << value_cell(paper.value("multiplicative_v_per_g", json()), json())
        << value_cell(t.value("scale_factor_v_per_g", json()),
                      u.value("scale_factor_v_per_g", json()))
        << value_cell(t.value("k2_g_per_g2", json()), u.value("k2_g_per_g2", json()))
        << value_cell(t.value("k3_g_per_g3", json()), u.value("k3_g_per_g3", json()))
        << value_cell(t.value("misalignment_p_rad", json()), u.value("misalignment_p_rad", json()))
        << value_cell(t.value("residual_rms_v", json()), json()) << "</tr>";
    }
    h << "</table>";
    if (cal.contains("matrix")) {
      const json& m = cal.at("matrix");
      h << "<h2>Three-axis linear model (12 parameters)</h2><p>residual RMS "
        << fmt(m.at("residual_rms_g").get<double>()) << " g over " << m.value("positions", 0)
        << " positions</p><table><tr><th></th><th>offset, V</th>"
        << "<th>S x, V/g</th><th>S y, V/g</th><th>S z, V/g</th></tr>";
      for (int c = 0; c < 3; ++c) {
        h << "<tr><th>u_"
          << "xyz"[c] << "</th>" << value_cell(m["offset_v"][c], m["uncertainty"]["offset_v"][c]);
        for (int k = 0; k < 3; ++k)
          h << value_cell(m["sensitivity_v_per_g"][c][k],
                          m["uncertainty"]["sensitivity_v_per_g"][c][k]);
        h << "</tr>";
      }
      h << "</table>";
    }
    if (cal.contains("norm")) {
      const json& n = cal.at("norm");
      h << "<h2>Gravity-norm model (9 parameters)</h2><p>residual RMS "
        << fmt(n.at("residual_rms_g").get<double>()) << " g, " << n.value("iterations", 0)
        << " iterations; bias " << n["bias"].dump() << " V, scale " << n["scale_per_g"].dump()
        << " V/g, misalignment " << n["misalignment_rad"].dump() << " rad</p>";
    }
    for (const auto& [axis, a] : axes.items()) {
      if (!a.contains("tumble")) continue;
      std::vector<double> x, u, r;
      for (const auto& p : a["tumble"]["residuals"]) {
        x.push_back(p["angle_deg"].get<double>() < 0 ? p["angle_deg"].get<double>() + 360
                                                     : p["angle_deg"].get<double>());
        u.push_back(p["output_v"].get<double>());
        r.push_back(p["residual_v"].get<double>() * 1e6);
      }
      const double add = a.contains("paper") ? a["paper"]["additive_v"].get<double>()
                                             : a["tumble"]["bias_v"].get<double>();
      const double c = a.contains("paper") ? a["paper"]["multiplicative_v_per_g"].get<double>()
                                           : a["tumble"]["scale_factor_v_per_g"].get<double>();
      std::vector<double> corrected, in_g;
      for (double v : u) {
        corrected.push_back(v - add);
        in_g.push_back((v - add) / c);
      }
      h << "<h2>Axis " << axis << "</h2><div class='figs'>"
        << svg_plot("output against angle", "U (V)", x, u)
        << svg_plot("corrected for the additive error", "U - U_add (V)", x, corrected)
        << svg_plot("corrected for both", "a (g)", x, in_g)
        << svg_plot("tumble fit residuals", "residual (uV)", x, r) << "</div>";
    }
  }

  // Noise: every dwell position, per channel.
  const double nplc = seq.value("meter", json::object()).value("nplc", 10.0);
  const double mains = run.value("bench", json::object()).value("mains_frequency_hz", 50.0);
  const double integration_s = nplc / mains;
  bool any_dwell = false;
  std::ostringstream noise;
  noise << "<h2>Noise</h2><p>integration time " << fmt(integration_s) << " s (NPLC " << fmt(nplc)
        << "). Theoretical SNR gain of nine summed sensors: "
        << fmt(calibration::summed_sensors_snr_gain_db(9), "%.2f")
        << " dB (the paper reports 11.87 to 13.56 "
           "dB).</p><table><tr><th>position</th><th>channel</th>"
           "<th>readings</th><th>RMS noise, V</th><th>density, V/&radic;Hz</th><th>Allan deviation "
           "at &tau;0, V</th></tr>";
  for (const auto& r : records) {
    if (r.value("type", "") != "reading" || !r.value("dwell", false)) continue;
    any_dwell = true;
    for (const auto& [channel, ch] : r["channels"].items()) {
      const auto v = ch["samples_v"].get<std::vector<double>>();
      if (v.size() < 2) continue;
      const double rms = calibration::sample_std_dev_of(v);
      noise << "<tr><td>" << r["position"] << "</td><td>" << channel << "</td><td>" << v.size()
            << "</td><td>" << fmt(rms) << "</td><td>"
            << fmt(calibration::noise_density_from_rms(rms, integration_s)) << "</td><td>"
            << fmt(calibration::overlapping_allan_deviation(v, integration_s, 1)) << "</td></tr>";
    }
  }
  noise << "</table>";
  if (any_dwell) h << noise.str();
  h << "<h2>Readings</h2><details><summary>readings.csv</summary><pre>" << escape(csv_text)
    << "</pre></details></body></html>\n";
  return h.str();
}

}  // namespace calbench::daemon
