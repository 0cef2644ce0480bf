// report.html: the page in its order (report.hpp), what it reads of run.json, the run's
// identity and measurement conditions; the sections of the calibration and of the noise are
// written by report_tables.cpp, report_figures.cpp and report_noise.cpp.
#include "report.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>
#include <limits>
#include <ostream>
#include <sstream>

#include "calbench/calibration/result_json.hpp"
#include "report_parts.hpp"

namespace calbench::daemon {
namespace report {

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

namespace {

// The std::to_chars form of a pattern "%.Ng", "%.Nf" or "%.Ne", which it writes as printf does
// in the C locale (the page's numbers never depend on a locale); nullopt for any other pattern.
struct CharsFormat {
  std::chars_format format;
  int precision;
};
std::optional<CharsFormat> chars_format_of(std::string_view pattern) {
  if (pattern.size() < 4 || pattern.size() > 5 || !pattern.starts_with("%.")) return std::nullopt;
  int precision = 0;
  for (const char c : pattern.substr(2, pattern.size() - 3)) {
    if (c < '0' || c > '9') return std::nullopt;
    precision = precision * 10 + (c - '0');
  }
  switch (pattern.back()) {
    case 'g':
      return CharsFormat{std::chars_format::general, precision};
    case 'f':
      return CharsFormat{std::chars_format::fixed, precision};
    case 'e':
      return CharsFormat{std::chars_format::scientific, precision};
    default:
      return std::nullopt;
  }
}

}  // namespace

std::string fmt(double v, const char* pattern) {
  char b[64];
  // The NaNs and infinities, any other pattern, and a number longer than the 63 characters
  // printf keeps of it here: printf itself.
  if (const std::optional<CharsFormat> f = chars_format_of(pattern); f && std::isfinite(v)) {
    const auto [end, error] = std::to_chars(b, b + sizeof b - 1, v, f->format, f->precision);
    if (error == std::errc()) return std::string(b, end);
  }
  std::snprintf(b, sizeof b, pattern, v);
  return b;
}

namespace {

// A member of run.json with its pointer, read by type; a member of another type is a
// RunJsonError naming the pointer.
struct RunMember {
  const json* value;  // nullptr: absent
  std::string pointer;

  RunMember at(const char* key) const {
    const std::string p = pointer + "/" + key;
    if (!value || value->is_null()) return {nullptr, p};
    if (!value->is_object()) throw RunJsonError("run.json", pointer, "is not an object");
    const auto it = value->find(key);
    return {it == value->end() ? nullptr : &*it, p};
  }
  bool present() const { return value && !value->is_null(); }
  std::string string() const {
    if (!value) return "";
    if (!value->is_string()) throw RunJsonError("run.json", pointer, "is not a string");
    return value->get<std::string>();
  }
  // A member shown as it stands: a string as its text, anything else as its JSON.
  std::string text() const {
    if (!present()) return "";
    return value->is_string() ? value->get<std::string>() : value->dump();
  }
  // NaN for null (a NaN written by a JSON writer).
  double number(double fallback) const {
    if (!value) return fallback;
    if (value->is_null()) return std::numeric_limits<double>::quiet_NaN();
    if (!value->is_number()) throw RunJsonError("run.json", pointer, "is not a number");
    return value->get<double>();
  }
  std::optional<double> number_if_number() const {
    return value && value->is_number() ? std::optional<double>(value->get<double>()) : std::nullopt;
  }
};

}  // namespace

ReportRun report_run(const json& document) {
  const RunMember run{&document, ""};
  const RunMember sequence = run.at("sequence"), meta = sequence.at("metadata");
  const RunMember meter = sequence.at("meter"), bench = run.at("bench");
  ReportRun r;
  r.id = run.at("id").string();
  r.state = run.at("state").string();
  r.started = run.at("started").string();
  r.ended = run.at("ended").string();
  r.software_version = run.at("software_version").string();
  r.sequence_name = sequence.at("name").string();
  r.sensor_serial = meta.at("sensor_serial").text();
  r.operator_name = meta.at("operator").text();
  r.notes = meta.at("notes").text();
  if (const RunMember t = meta.at("temperature_c"); t.value) r.temperature_c = t.text();
  r.bench_name = bench.at("name").text();
  if (const RunMember instruments = run.at("instruments"); instruments.present()) {
    if (!instruments.value->is_object())
      throw RunJsonError("run.json", instruments.pointer, "is not an object");
    for (const auto& [name, idn] : instruments.value->items())
      r.instruments.emplace_back(name, idn.is_string() ? idn.get<std::string>() : idn.dump());
  }
  // The record store's equipment check (issue 22): a run allowed with equipment past due says so.
  r.equipment = equipment_of_run_json(document);
  if (const RunMember o = run.at("equipment").at("override"); o.value && *o.value == true) {
    std::string past_due;
    for (const CertificateEquipment& e : r.equipment)
      if (e.past_due)
        past_due += (past_due.empty() ? "" : "; ") + e.instrument + " (asset " + e.asset_number +
                    ", due " + e.due_date + ")";
    r.instruments.emplace_back("equipment override",
                               "run with reference equipment past its calibration due date: " +
                                   (past_due.empty() ? std::string("none found") : past_due));
  }
  if (const RunMember inputs = bench.at("uncertainty_inputs");
      inputs.present() && inputs.value->is_object())
    r.uncertainty_inputs = inputs.value->dump();
  r.nplc = meter.at("nplc").number(10.0);
  r.mains_frequency_hz = bench.at("mains_frequency_hz").number(50.0);
  r.range_v = meter.at("range_v").number_if_number();
  r.trigger_delay_s = meter.at("trigger_delay_s").number_if_number();
  r.range_text = meter.at("range_v").text();
  r.samples_per_position_text = meter.at("samples_per_position").text();
  r.autozero_text = meter.at("autozero").text();
  r.autozero_off = r.autozero_text == "off";
  r.trigger_delay_text = meter.at("trigger_delay_s").text();
  if (const RunMember t = bench.at("time_scale"); t.value) r.time_scale_text = t.text();
  if (const RunMember ms = bench.at("simulation").at("multisensor");
      ms.present() && ms.value->is_object()) {
    const RunMember elements = ms.at("elements");
    if (elements.value && !elements.value->is_number())
      throw RunJsonError("run.json", elements.pointer, "is not a number");
    r.multisensor_elements = elements.value ? elements.value->get<std::size_t>() : 9;
  }
  return r;
}

namespace {

// The meters' settings the report shows (every meter is configured alike).
struct MeterConditions {
  double nplc = 10, mains_hz = 50, integration_s = 0.2;
  std::string range_v, samples_per_position, autozero, trigger_delay_s, time_scale;
};

// As the journal's start (or resumed) record says the meters were configured; a journal written
// before the records library has none, and the sequence and bench in run.json stand in.
MeterConditions meter_conditions(const ReportData& data, const ReportRun& run) {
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
  c.nplc = run.nplc;
  c.mains_hz = run.mains_frequency_hz;
  c.integration_s = c.nplc / c.mains_hz;
  c.range_v = run.range_text;
  c.samples_per_position = run.samples_per_position_text;
  c.autozero = run.autozero_text;
  c.trigger_delay_s = run.trigger_delay_text;
  if (run.time_scale_text) c.time_scale = *run.time_scale_text;
  return c;
}

void write_head(std::ostream& h, const ReportRun& run, const CertificateBlock* cert) {
  h << "<!DOCTYPE html><html><head><meta charset='utf-8'><title>"
    << (cert ? "Calibration certificate " + escape(cert->number) : "calbench run " + escape(run.id))
    << "</title><style>body{font-family:sans-serif;margin:1.5em;max-width:1100px;color:#111}"
       "table{border-collapse:collapse;margin:0.6em 0}td,th{border:1px solid #bbb;padding:2px "
       "6px;text-align:right;font-size:12px}th{background:#eee}td.l{text-align:left}"
       "caption{text-align:left;font-weight:bold;padding:3px 0}.rejected{color:#b00}"
       ".trusted{color:#060}.uncounted{color:#777}.sum td{background:#f6f6f6}"
       ".figs{display:flex;flex-wrap:wrap;gap:6px}.partial{background:#fee;padding:6px}"
       "@media print{body{margin:0;max-width:none}.figs svg{width:48%;height:auto}"
       "h2{page-break-after:avoid}table,svg{page-break-inside:avoid}"
       "table.annex-table,table.budget{page-break-inside:auto}}</style>";
  write_print_style(h, run, cert);
  h << "</head><body>";
}

void write_identification(std::ostream& h, const ReportRun& run) {
  h << "<h2>The run</h2><table>"
    << "<tr><th>run</th><td class='l'>" << escape(run.id) << "</td></tr>"
    << "<tr><th>sequence</th><td class='l'>" << escape(run.sequence_name) << "</td></tr>"
    << "<tr><th>sensor serial</th><td class='l'>" << escape(run.sensor_serial)
    << "</td></tr><tr><th>operator</th><td class='l'>" << escape(run.operator_name)
    << "</td></tr><tr><th>bench</th><td class='l'>" << escape(run.bench_name)
    << "</td></tr><tr><th>state</th><td class='l'>" << escape(run.state)
    << "</td></tr><tr><th>started</th><td class='l'>" << escape(run.started)
    << "</td></tr><tr><th>ended</th><td class='l'>" << escape(run.ended)
    << "</td></tr><tr><th>software</th><td class='l'>" << escape(run.software_version)
    << "</td></tr>";
  for (const auto& [name, idn] : run.instruments)
    h << "<tr><th>" << escape(name) << "</th><td class='l'>" << escape(idn) << "</td></tr>";
  h << "</table>";
}

void write_conditions(std::ostream& h, const ReportRun& run, const nlohmann::json& run_json,
                      const ReportData& data) {
  const MeterConditions c = meter_conditions(data, run);
  h << "<h2>Measurement conditions</h2><table>"
    << "<tr><th>meter range</th><td class='l'>" << escape(c.range_v)
    << " V</td></tr><tr><th>integration</th><td class='l'>NPLC " << fmt(c.nplc) << " at "
    << fmt(c.mains_hz) << " Hz mains (" << fmt(c.integration_s) << " s)</td></tr>"
    << "<tr><th>samples per position</th><td class='l'>" << escape(c.samples_per_position)
    << "</td></tr>"
    << "<tr><th>autozero</th><td class='l'>" << escape(c.autozero)
    << "</td></tr><tr><th>trigger delay</th><td class='l'>" << escape(c.trigger_delay_s)
    << "</td></tr>";
  const bool measured = data.conditions && data.conditions->count > 0;
  if (measured) write_environment_rows(h, run, data);
  write_temperature_rows(h, run, run_json, measured);
  write_uncertainty_inputs(h, run_json);
  if (!c.time_scale.empty())
    h << "<tr><th>bench</th><td class='l'>simulated (time scale " << escape(c.time_scale)
      << ")</td></tr>";
  if (!run.notes.empty())
    h << "<tr><th>notes</th><td class='l'>" << escape(run.notes) << "</td></tr>";
  h << "</table>";
}

void write_method(std::ostream& h) {
  h << "<h2>Method</h2><p>Multiposition (tumble) test after Smelko et al.: each axis is turned "
       "through gravity; the paper's constants (eq. 3 mean, eq. 6 half peak-to-peak) are shown "
       "beside the IEEE 1293 tumble model fitted by harmonic least squares, the three-axis "
       "matrix models (12 parameters, and with the second-order terms) and the gravity-norm "
       "model. Uncertainties after the GUM (JCGM 100) with a Monte Carlo check (JCGM 101); "
       "values are rounded as GUM 7.2.6 (U to two significant digits). A model whose residuals "
       "exceed what the noise explains is marked rejected (lack-of-fit test, p &lt; 0.01); "
       "positions with a residual over 4 &sigma; are flagged and kept.</p>";
}

// The calibration's sections: marks, results, tables, budgets, models, figures.
void write_calibration(std::ostream& h, const calibration::CalibrationResult& cal,
                       const nlohmann::json& cal_json) {
  write_marks(h, cal);
  write_results(h, cal, cal_json);
  write_budgets(h, cal_json);
  write_three_axis_and_norm(h, cal, cal_json);
  for (const auto& axis : cal.axes)
    if (axis && axis->tumble) write_axis_figures(h, *axis);
}

}  // namespace
}  // namespace report

void write_report_html(std::ostream& h, const nlohmann::json& run_json, const TextSource& csv,
                       const calibration::CalibrationResult* calibration, const ReportData& data,
                       const CertificateBlock* certificate) {
  write_report_html(h, run_json, csv, calibration, nullptr, data, certificate);
}

void write_report_html(std::ostream& h, const nlohmann::json& run_json, const TextSource& csv,
                       const calibration::CalibrationResult* calibration,
                       const std::string* calibration_text, const ReportData& data,
                       const CertificateBlock* certificate) {
  using namespace report;
  const ReportRun run = report_run(run_json);
  write_head(h, run, certificate);
  write_certificate_head(h, run, certificate);
  write_identification(h, run);
  write_equipment(h, run, certificate);
  write_conditions(h, run, run_json, data);
  write_method(h);
  if (calibration) {
    // The sections read the models' values and budgets; the figures take the residuals from
    // the typed result.
    write_calibration(h, *calibration, calibration::to_json_without_residuals(*calibration));
  } else if (run.state == "completed" && !data.any_sweep) {
    h << "<p>This run has no sweep: it measured dwell positions only (see Noise).</p>";
  } else {
    h << "<p>No calibration yet: no sweep has completed.</p>";
  }
  h << noise_section(run, data);
  write_certificate_end(h, run, certificate);
  // The annexes print: the certificate is the whole page, "reproduced in full".
  if (calibration) {
    h << "<section class='annex'><h2>Annex A: every figure of calibration.json</h2><p>by JSON "
         "pointer, 10 significant digits</p><table class='annex-table'><tr><th>pointer</th>"
         "<th>value</th></tr>";
    if (calibration_text) {
      write_annex_rows(h, *calibration_text);
    } else {
      write_annex_rows(h, calibration::to_json_text(*calibration));
    }
    h << "</table></section>";
  }
  h << "<section class='annex'><h2>Annex " << (calibration ? "B" : "A")
    << ": the readings (readings.csv)</h2><pre>";
  csv([&](std::string_view piece) { write_escaped(h, piece); });
  h << "</pre></section></body></html>\n";
}

void write_report_html(std::ostream& h, const nlohmann::json& run, const TextSource& csv,
                       const nlohmann::json* calibration, const ReportData& data,
                       const CertificateBlock* certificate) {
  if (!calibration)
    return write_report_html(h, run, csv,
                             static_cast<const calibration::CalibrationResult*>(nullptr), data,
                             certificate);
  const calibration::CalibrationResult typed = calibration::calibration_from_json(*calibration);
  write_report_html(h, run, csv, &typed, data, certificate);
}

void write_report_html(std::ostream& h, const nlohmann::json& run, const TextSource& csv,
                       const std::string* calibration_text, const ReportData& data,
                       const CertificateBlock* certificate) {
  if (!calibration_text)
    return write_report_html(h, run, csv,
                             static_cast<const calibration::CalibrationResult*>(nullptr), data,
                             certificate);
  const calibration::CalibrationResult typed =
      calibration::calibration_from_json_text(*calibration_text);
  // Annex A from the typed value's own text, as before: a file may hold members its reader
  // does not keep.
  write_report_html(h, run, csv, &typed, data, certificate);
}

std::string report_html(const nlohmann::json& run, const std::string& csv_text,
                        const calibration::CalibrationResult* calibration, const ReportData& data,
                        const CertificateBlock* certificate) {
  std::ostringstream h;
  write_report_html(
      h, run, [&](const TextSink& sink) { sink(csv_text); }, calibration, data, certificate);
  return std::move(h).str();
}

std::string report_html(const nlohmann::json& run, const std::string& csv_text,
                        const std::optional<nlohmann::json>& calibration, const ReportData& data,
                        const CertificateBlock* certificate) {
  if (!calibration)
    return report_html(run, csv_text, static_cast<const calibration::CalibrationResult*>(nullptr),
                       data, certificate);
  const calibration::CalibrationResult typed = calibration::calibration_from_json(*calibration);
  return report_html(run, csv_text, &typed, data, certificate);
}

}  // namespace calbench::daemon
