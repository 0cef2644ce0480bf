// report.html as a calibration certificate (ISO/IEC 17025:2017 7.8.2.1 and 7.8.4.1): the
// identification on every printed page with "page n of m", the title, the laboratory, the
// customer and the item, the reference equipment with their certificates, the temperature and
// the reference temperature, traceability, the statements and the signatory block; without a
// CertificateBlock, a draft that says so on every page.
#include <algorithm>
#include <cstdio>
#include <ostream>
#include <stdexcept>
#include <string>

#include "budget_inputs.hpp"
#include "report_parts.hpp"

namespace calbench::daemon {
namespace {

using nlohmann::json;

// A member of the certificate's JSON as a string: absent is "", another type an error.
std::string string_member(const json& j, const char* key, std::string_view source,
                          const std::string& pointer) {
  const auto it = j.find(key);
  if (it == j.end() || it->is_null()) return "";
  if (!it->is_string())
    throw std::invalid_argument(std::string(source) + ": " + pointer + "/" + key +
                                ": is not a string");
  return it->get<std::string>();
}

void refuse_unknown(const json& j, std::initializer_list<std::string_view> known,
                    std::string_view source, const std::string& pointer) {
  for (const auto& [key, value] : j.items()) {
    bool found = false;
    for (std::string_view k : known) found = found || k == key;
    if (!found)
      throw std::invalid_argument(std::string(source) + ": " + pointer + "/" + key +
                                  ": is not a member of a certificate block");
  }
}

CertificateEquipment equipment_from_json(const json& e, std::string_view source,
                                         const std::string& pointer) {
  if (!e.is_object())
    throw std::invalid_argument(std::string(source) + ": " + pointer + ": is not an object");
  refuse_unknown(e,
                 {"instrument", "description", "asset_number", "certificate_number", "due_date",
                  "budget_uses_certificate", "past_due", "stated_uncertainty"},
                 source, pointer);
  CertificateEquipment q;
  q.instrument = string_member(e, "instrument", source, pointer);
  q.stated_uncertainty = string_member(e, "stated_uncertainty", source, pointer);
  q.description = string_member(e, "description", source, pointer);
  q.asset_number = string_member(e, "asset_number", source, pointer);
  q.certificate_number = string_member(e, "certificate_number", source, pointer);
  q.due_date = string_member(e, "due_date", source, pointer);
  for (const auto& [key, flag] : {std::pair{"budget_uses_certificate", &q.budget_uses_certificate},
                                  std::pair{"past_due", &q.past_due}}) {
    const auto it = e.find(key);
    if (it == e.end() || it->is_null()) continue;
    if (!it->is_boolean())
      throw std::invalid_argument(std::string(source) + ": " + pointer + "/" + key +
                                  ": is not true or false");
    *flag = it->get<bool>();
  }
  return q;
}

// The U and k of a certificate's DC voltage ranges as one line of text.
std::string stated_text(const json& stated) {
  std::string out;
  try {
    for (const auto& r : stated_dc_voltage(stated, "run.json")) {
      char text[200];
      std::snprintf(text, sizeof text,
                    "U = %.4g %% of reading + %.4g %% of range, k = %g (%g V range)",
                    r.expanded.reading_fraction * 100, r.expanded.range_fraction * 100,
                    r.coverage_factor, r.range_v);
      out += (out.empty() ? "" : "; ") + std::string(text);
    }
  } catch (const std::invalid_argument&) {
    return "";
  }
  if (const auto s = stated.find("source");
      !out.empty() && s != stated.end() && s->is_string() && !s->get<std::string>().empty())
    out += " (" + s->get<std::string>() + ")";
  return out;
}

}  // namespace

std::vector<CertificateEquipment> equipment_of_run_json(const json& run) {
  std::vector<CertificateEquipment> out;
  if (!run.is_object()) return out;
  const auto equipment = run.find("equipment");
  if (equipment == run.end() || !equipment->is_object()) return out;
  const auto instruments = equipment->find("instruments");
  if (instruments == equipment->end() || !instruments->is_object()) return out;
  // The bench config's order (stages, then meters), then any other instrument checked.
  std::vector<std::string> order, meters;
  if (const auto bench = run.find("bench"); bench != run.end() && bench->is_object())
    for (const char* list : {"stages", "meters"})
      if (const auto l = bench->find(list); l != bench->end() && l->is_array())
        for (const json& i : *l) {
          if (!i.is_object() || !i.contains("name") || !i["name"].is_string()) continue;
          const std::string name = i["name"];
          if (std::string_view(list) == "meters") meters.push_back(name);
          if (instruments->contains(name)) order.push_back(name);
        }
  // Whether the budget used a certificate is decided as the budget decides it, from run.json.
  const std::vector<std::string> used = instruments_using_certificate(*equipment, meters);
  for (const auto& [name, entry] : instruments->items())
    if (std::find(order.begin(), order.end(), name) == order.end()) order.push_back(name);
  for (const std::string& name : order) {
    const json& e = instruments->at(name);
    if (!e.is_object()) continue;
    const auto text = [&](const char* key) {
      const auto it = e.find(key);
      return it != e.end() && it->is_string() ? it->get<std::string>() : std::string();
    };
    CertificateEquipment q;
    q.instrument = name;
    q.asset_number = text("asset");
    q.certificate_number = text("certificate_number");
    q.due_date = text("due_date");
    q.past_due = e.value("past_due", false) == true;
    q.budget_uses_certificate = std::find(used.begin(), used.end(), name) != used.end();
    if (q.budget_uses_certificate && e.contains("stated_uncertainty"))
      q.stated_uncertainty = stated_text(e["stated_uncertainty"]);
    out.push_back(std::move(q));
  }
  return out;
}

CertificateBlock certificate_block_from_json(const json& j, std::string_view source) {
  if (!j.is_object()) throw std::invalid_argument(std::string(source) + ": /: is not an object");
  refuse_unknown(j,
                 {"number", "revision", "reissue_reason", "issued_date", "signatory",
                  "signatory_role", "lab_name", "lab_address", "place", "customer",
                  "customer_address", "dut", "received_date", "equipment", "traceability"},
                 source, "");
  CertificateBlock c;
  c.number = string_member(j, "number", source, "");
  c.reissue_reason = string_member(j, "reissue_reason", source, "");
  c.issued_date = string_member(j, "issued_date", source, "");
  c.signatory = string_member(j, "signatory", source, "");
  c.signatory_role = string_member(j, "signatory_role", source, "");
  c.lab_name = string_member(j, "lab_name", source, "");
  c.lab_address = string_member(j, "lab_address", source, "");
  c.place = string_member(j, "place", source, "");
  c.customer = string_member(j, "customer", source, "");
  c.customer_address = string_member(j, "customer_address", source, "");
  c.received_date = string_member(j, "received_date", source, "");
  c.traceability = string_member(j, "traceability", source, "");
  if (const auto it = j.find("revision"); it != j.end()) {
    if (!it->is_number_integer() || it->get<long long>() < 1)
      throw std::invalid_argument(std::string(source) + ": /revision: is not an integer >= 1");
    c.revision = it->get<int>();
  }
  if (const auto it = j.find("dut"); it != j.end()) {
    if (!it->is_object())
      throw std::invalid_argument(std::string(source) + ": /dut: is not an object");
    refuse_unknown(*it, {"manufacturer", "model", "serial", "description"}, source, "/dut");
    c.dut_manufacturer = string_member(*it, "manufacturer", source, "/dut");
    c.dut_model = string_member(*it, "model", source, "/dut");
    c.dut_serial = string_member(*it, "serial", source, "/dut");
    c.dut_description = string_member(*it, "description", source, "/dut");
  }
  if (const auto it = j.find("equipment"); it != j.end()) {
    if (!it->is_array())
      throw std::invalid_argument(std::string(source) + ": /equipment: is not an array");
    for (std::size_t i = 0; i < it->size(); ++i)
      c.equipment.push_back(
          equipment_from_json((*it)[i], source, "/equipment/" + std::to_string(i)));
  }
  for (const auto& [key, value] :
       {std::pair{"number", &c.number}, std::pair{"issued_date", &c.issued_date},
        std::pair{"signatory", &c.signatory}, std::pair{"lab_name", &c.lab_name}})
    if (value->empty())
      throw std::invalid_argument(std::string(source) + ": /" + key +
                                  ": is required for a certificate");
  return c;
}

namespace report {
namespace {

// `s` as a CSS string's content: quotes and backslashes escaped, and '<' so that no text can
// close the style element.
std::string css_string(std::string_view s) {
  std::string out;
  for (char c : s) {
    if (c == '"' || c == '\\') {
      out += '\\';
      out += c;
    } else if (c == '<') {
      out += "\\3C ";
    } else if (c == '\n' || c == '\r') {
      out += ' ';
    } else {
      out += c;
    }
  }
  return out;
}

std::string or_not_stated(const std::string& s) {
  return s.empty() ? std::string("<span class='uncounted'>not stated</span>") : escape(s);
}

std::string identification(const ReportRun& run, const CertificateBlock* cert) {
  if (!cert) return "DRAFT, not a certificate: run " + run.id;
  return "Calibration certificate " + cert->number + ", revision " + std::to_string(cert->revision);
}

void row(std::ostream& h, const char* name, const std::string& html_value) {
  h << "<tr><th>" << name << "</th><td class='l'>" << html_value << "</td></tr>";
}

// The date part of an ISO 8601 time ("2026-12-24T18:00:00Z" -> "2026-12-24").
std::string date_of(const std::string& time) { return time.substr(0, time.find('T')); }

}  // namespace

void write_print_style(std::ostream& h, const ReportRun& run, const CertificateBlock* cert) {
  const std::string id = css_string(identification(run, cert));
  h << "<style>@page{size:A4;margin:18mm 12mm 16mm 12mm;"
       "@top-left{content:\""
    << id
    << "\";font:9px sans-serif;color:#333}"
       "@top-right{content:\""
    << (cert ? css_string(cert->lab_name.empty() ? "laboratory not stated" : cert->lab_name)
             : std::string("not issued"))
    << "\";font:9px sans-serif;color:#333}"
       "@bottom-left{content:\""
    << (cert ? "Not to be reproduced except in full." : "Draft: not a certificate.")
    << "\";font:9px sans-serif;color:#333}"
       "@bottom-right{content:\"page \" counter(page) \" of \" counter(pages);"
       "font:9px sans-serif;color:#333}}"
       ".draft{border:3px solid #b00;color:#b00;padding:6px;font-weight:bold}"
       ".annex{page-break-before:always}table.inputs td,table.inputs th{font-size:11px}"
       ".signature td{height:3em;min-width:14em}"
       "table.equipment td:nth-child(n+3):nth-child(-n+5){white-space:nowrap}</style>";
}

void write_certificate_head(std::ostream& h, const ReportRun& run, const CertificateBlock* cert) {
  if (!cert) {
    h << "<h1>Calibration report (draft): run " << escape(run.id) << "</h1>"
      << "<p class='draft'>DRAFT, not a certificate: no certificate number, no date of issue, no "
         "signatory. The results below are a record of the run; a laboratory issues a "
         "certificate from them (docs/operations.md, \"Issuing a certificate\").</p>";
    return;
  }
  const CertificateBlock& c = *cert;
  h << "<h1>Calibration certificate " << escape(c.number) << "</h1><table class='certificate'>";
  row(h, "certificate number", escape(c.number));
  row(h, "revision",
      std::to_string(c.revision) +
          (c.reissue_reason.empty() ? std::string() : " (" + escape(c.reissue_reason) + ")"));
  row(h, "date of issue", or_not_stated(c.issued_date));
  row(h, "laboratory", or_not_stated(c.lab_name) + "<br>" + or_not_stated(c.lab_address));
  row(h, "place of calibration",
      c.place.empty() ? "at the laboratory, bench " + escape(run.bench_name) : escape(c.place));
  row(h, "customer",
      or_not_stated(c.customer) +
          (c.customer_address.empty() ? "" : "<br>" + escape(c.customer_address)));
  row(h, "item calibrated",
      "accelerometer: manufacturer " + or_not_stated(c.dut_manufacturer) + ", model " +
          or_not_stated(c.dut_model) + ", serial " +
          or_not_stated(c.dut_serial.empty() ? run.sensor_serial : c.dut_serial) +
          (c.dut_description.empty() ? "" : "; " + escape(c.dut_description)));
  if (!c.received_date.empty()) row(h, "date of receipt", escape(c.received_date));
  row(h, "date of calibration",
      escape(date_of(run.started)) +
          (date_of(run.ended) != date_of(run.started) && !run.ended.empty()
               ? " to " + escape(date_of(run.ended))
               : std::string()) +
          " (run " + escape(run.id) + ")");
  row(h, "method",
      "multiposition (tumble) test, calbench " + escape(run.software_version) + ", sequence " +
          escape(run.sequence_name) + " (see Method)");
  h << "</table>";
}

void write_equipment(std::ostream& h, const ReportRun& run, const CertificateBlock* cert) {
  h << "<h2>Reference equipment</h2><table class='equipment'><tr><th>instrument</th>"
       "<th>identification</th><th>asset</th><th>certificate</th><th>due</th>"
       "<th>uncertainty used by the budget</th></tr>";
  const std::vector<CertificateEquipment>& listed =
      cert && !cert->equipment.empty() ? cert->equipment : run.equipment;
  if (!listed.empty()) {
    for (const CertificateEquipment& e : listed) {
      std::string idn = e.description;
      for (const auto& [name, identity] : run.instruments)
        if (idn.empty() && name == e.instrument) idn = identity;
      h << "<tr><td class='l'>" << escape(e.instrument) << "</td><td class='l'>" << escape(idn)
        << "</td><td class='l'>" << or_not_stated(e.asset_number) << "</td><td class='l'>"
        << (e.certificate_number.empty() ? std::string("none on record")
                                         : escape(e.certificate_number))
        << "</td><td class='l'>" << or_not_stated(e.due_date)
        << (e.past_due ? " <span class='rejected'>(past due: used by override)</span>" : "")
        << "</td><td class='l'>"
        << (e.budget_uses_certificate
                ? "the certificate's stated U and k" + (e.stated_uncertainty.empty()
                                                            ? std::string()
                                                            : ": " + escape(e.stated_uncertainty))
                : std::string("<b>data-sheet fallback</b>: the manufacturer's specification, "
                              "not a calibration certificate"))
        << "</td></tr>";
    }
    // A bench instrument tied to no asset has no entry: it is a data-sheet fallback too.
    for (const auto& [name, identity] : run.instruments) {
      const bool listed_already =
          name == "equipment override" ||
          std::any_of(listed.begin(), listed.end(),
                      [&](const CertificateEquipment& e) { return e.instrument == name; });
      if (!listed_already)
        h << "<tr><td class='l'>" << escape(name) << "</td><td class='l'>" << escape(identity)
          << "</td><td class='l'>none</td><td class='l'>none on record</td><td "
             "class='l'>&ndash;</td><td class='l'><b>data-sheet fallback</b>: the manufacturer's "
             "specification, not a calibration certificate</td></tr>";
    }
  } else {
    for (const auto& [name, identity] : run.instruments)
      h << "<tr><td class='l'>" << escape(name) << "</td><td class='l'>" << escape(identity)
        << "</td><td class='l'>not recorded</td><td class='l'>none on record</td><td "
           "class='l'>&ndash;</td><td class='l'><b>data-sheet fallback</b>: the manufacturer's "
           "specification, not a calibration certificate</td></tr>";
  }
  h << "</table>";
}

void write_temperature_rows(std::ostream& h, const ReportRun& run, const json& run_json,
                            bool measured) {
  const json* declared = nullptr;
  if (const auto bench = run_json.find("bench"); bench != run_json.end() && bench->is_object())
    if (const auto ui = bench->find("uncertainty_inputs"); ui != bench->end() && ui->is_object())
      if (const auto t = ui->find("temperature"); t != ui->end() && t->is_object()) declared = &*t;
  if (!measured)
    h << "<tr><th>temperature</th><td class='l'>"
      << (run.temperature_c ? escape(*run.temperature_c) + " &deg;C (as recorded with the run)"
                            : std::string("not recorded (no environment sensor on the bench)"))
      << "</td></tr>";
  const auto number = [](const json& j, const char* key) -> std::optional<double> {
    const auto it = j.find(key);
    return it != j.end() && it->is_number() ? std::optional(it->get<double>()) : std::nullopt;
  };
  if (measured) {
    h << "<tr><th>temperature in the budget</th><td class='l'>the measured mean above, with "
         "the transmitter's accuracy, its resolution and the spread over the run</td></tr>"
      << "<tr><th>reference temperature</th><td class='l'>"
      << (declared ? "the results hold at " + fmt(number(*declared, "reference_c").value_or(25.0)) +
                         " &deg;C: the deviation of the measured temperature from it is counted "
                         "in the budget through the sensor's temperature coefficients"
                   : std::string("none declared: the results hold at the measured temperature "
                                 "above"))
      << "</td></tr>";
  } else if (declared) {
    const std::optional<double> value = number(*declared, "value_c"), u = number(*declared, "u_c");
    const double reference = number(*declared, "reference_c").value_or(25.0);
    h << "<tr><th>temperature in the budget</th><td class='l'>"
      << (value ? fmt(*value) + " &deg;C" + (u ? " (u = " + fmt(*u) + " &deg;C)" : std::string())
                : std::string("none"))
      << ", declared in the bench config (" << escape(declared->value("source", "no source"))
      << ")</td></tr><tr><th>reference temperature</th><td class='l'>the results hold at "
      << fmt(reference)
      << " &deg;C: the deviation of the campaign's temperature from it is counted in the budget "
         "through the sensor's temperature coefficients</td></tr>";
  } else {
    h << "<tr><th>reference temperature</th><td class='l'>none declared: the results hold at "
         "the temperature of the calibration, which was not measured, and the budget has no "
         "temperature term</td></tr>";
  }
}

void write_certificate_end(std::ostream& h, const ReportRun& run, const CertificateBlock* cert) {
  h << "<h2>Traceability</h2><p>";
  if (cert && !cert->traceability.empty()) {
    h << escape(cert->traceability);
  } else {
    h << "The voltages are traceable to the SI volt through the reference multimeters listed "
         "under Reference equipment, by their calibration certificates where one is cited; where "
         "the table says data-sheet fallback, the meter's manufacturer specification stands in "
         "and no traceability through a certificate is claimed for it. The angles are the rotary "
         "stage's encoder counts; the unit g of every result in V/g is the local gravity stated "
         "under Results.";
  }
  h << "</p><h2>Statements</h2><ul><li>The results relate only to the item calibrated, as "
       "received, under the conditions stated.</li><li>The expanded uncertainty U is the "
       "combined standard uncertainty multiplied by the coverage factor k stated with it, for a "
       "coverage probability of about 95 % (JCGM 100:2008, GUM).</li>"
       "<li>This certificate shall not be reproduced except in full without the written "
       "approval of the laboratory.</li>";
  if (!cert) h << "<li class='rejected'>This page is a draft, not a certificate.</li>";
  h << "</ul><h2>Authorization</h2><table class='signature'><tr><th>authorized by</th><td "
       "class='l'>"
    << (cert ? escape(cert->signatory) +
                   (cert->signatory_role.empty() ? "" : ", " + escape(cert->signatory_role))
             : std::string("not issued"))
    << "</td></tr><tr><th>date of issue</th><td class='l'>"
    << (cert ? or_not_stated(cert->issued_date) : std::string("not issued"))
    << "</td></tr><tr><th>signature</th><td class='l'></td></tr><tr><th>calibration by</th><td "
       "class='l'>"
    << or_not_stated(run.operator_name) << "</td></tr></table>";
}

}  // namespace report
}  // namespace calbench::daemon
