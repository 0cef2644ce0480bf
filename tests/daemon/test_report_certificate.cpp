// Issue 23 item 6: the report as a certificate. With a CertificateBlock the page carries what
// ISO/IEC 17025 7.8.2.1 and 7.8.4.1 ask (number and revision, date of issue, laboratory,
// customer, the item, the reference equipment with their certificates and due dates, the
// data-sheet fallback labelled, traceability, the statements, the signatory); without one it is
// a draft and says so, on every printed page too. Every number of calibration.json's budgets is
// on the page as calibration.json holds it (parsed back from the HTML's tables); the smaller
// items of the issue: the inputs as a table, fit-only u never beside a U, the published values
// of another sensor apart, nu_eff above the bound infinite.
#include <gtest/gtest.h>

#include <cstdio>
#include <set>
#include <sstream>

#include "calbench/calibration/readings_csv.hpp"
#include "calbench/calibration/result_json.hpp"
#include "engine/report_parts.hpp"
#include "engine/run_files.hpp"
#include "fake_bench.hpp"

namespace calbench::daemon::testing {
namespace {

using nlohmann::json;

// ---- The page's tables, parsed back --------------------------------------------------------

std::string unescape(std::string s) {
  const std::pair<const char*, const char*> entities[] = {{"&plusmn;", "\xC2\xB1"},
                                                          {"&infin;", "\xE2\x88\x9E"},
                                                          {"&nu;", "nu"},
                                                          {"&lt;", "<"},
                                                          {"&gt;", ">"},
                                                          {"&quot;", "\""},
                                                          {"&#39;", "'"},
                                                          {"&ndash;", "-"},
                                                          {"&deg;", "deg"},
                                                          {"&amp;", "&"}};
  for (const auto& [from, to] : entities)
    for (std::size_t at; (at = s.find(from)) != std::string::npos;)
      s.replace(at, std::string_view(from).size(), to);
  return s;
}

// The text of an HTML fragment: tags dropped (<br> a space), entities replaced, white space
// collapsed.
std::string text_of(std::string_view html) {
  std::string t;
  for (std::size_t i = 0; i < html.size(); ++i) {
    if (html[i] != '<') {
      t += html[i];
      continue;
    }
    const std::size_t close = html.find('>', i);
    if (html.substr(i, 4) == "<br>") t += ' ';
    i = close == std::string_view::npos ? html.size() : close;
  }
  t = unescape(t);
  std::string out;
  for (char c : t) {
    if (c == '\n' || c == '\t') c = ' ';
    if (!(c == ' ' && (out.empty() || out.back() == ' '))) out += c;
  }
  while (!out.empty() && out.back() == ' ') out.pop_back();
  return out;
}

struct Table {
  std::string caption;
  std::vector<std::vector<std::string>> rows;  // cell texts
};

// Every table of the page with its rows (a table inside a cell is a table of its own; the
// cell's text holds it too), in the order the tables close.
std::vector<Table> tables_of(const std::string& html) {
  struct Open {
    Table table;
    std::vector<std::string> row;
    std::size_t cell_start = 0, caption_start = 0;
  };
  std::vector<Table> out;
  std::vector<Open> open;
  for (std::size_t i = html.find('<'); i != std::string::npos; i = html.find('<', i + 1)) {
    const std::size_t end = html.find_first_of(" >", i + 1);
    if (end == std::string::npos) break;
    const std::string tag = html.substr(i + 1, end - i - 1);
    const std::size_t after = html.find('>', i) + 1;
    if (tag == "table") {
      open.emplace_back();
    } else if (open.empty()) {
      continue;
    } else if (tag == "/table") {
      out.push_back(std::move(open.back().table));
      open.pop_back();
    } else if (tag == "caption") {
      open.back().caption_start = after;
    } else if (tag == "/caption") {
      open.back().table.caption = text_of(
          std::string_view(html).substr(open.back().caption_start, i - open.back().caption_start));
    } else if (tag == "tr") {
      open.back().row.clear();
    } else if (tag == "/tr") {
      open.back().table.rows.push_back(std::move(open.back().row));
      open.back().row.clear();
    } else if (tag == "td" || tag == "th") {
      open.back().cell_start = after;
    } else if (tag == "/td" || tag == "/th") {
      open.back().row.push_back(text_of(
          std::string_view(html).substr(open.back().cell_start, i - open.back().cell_start)));
    }
  }
  return out;
}

std::string c_format(const char* pattern, double v) {
  char b[64];
  std::snprintf(b, sizeof b, pattern, v);
  return b;
}

// ---- Inputs ----------------------------------------------------------------------------------

const fs::path legacy_dir = source_dir / "tests" / "daemon" / "data" / "legacy-run";

json legacy_run() {
  json run = json::parse(slurp(legacy_dir / "run.json"));
  run["bench"]["uncertainty_inputs"] = {
      {"levelling", {{"bound_deg", 0.02}, {"source", "machinist's level"}}},
      {"temperature",
       {{"value_c", 23.5}, {"u_c", 0.3}, {"reference_c", 20}, {"source", "thermometer T-7"}}}};
  return run;
}

std::string legacy_page(const CertificateBlock* cert, json run = legacy_run()) {
  const json calibration = json::parse(slurp(legacy_dir / "calibration.json"));
  std::ostringstream out;
  write_report_html(
      out, run, [&](const TextSink& sink) { sink(slurp(legacy_dir / "readings.csv")); },
      &calibration, report_data(derive_from_journal(legacy_dir / "journal.jsonl")), cert);
  return std::move(out).str();
}

CertificateBlock lab_certificate() {
  return certificate_block_from_json(
      json{
          {"number", "CAL-2026-0042"},
          {"revision", 2},
          {"reissue_reason", "customer's address corrected"},
          {"issued_date", "2026-12-24"},
          {"signatory", "Dr. A. Quality"},
          {"signatory_role", "head of the laboratory"},
          {"lab_name", "Example Metrology Lab"},
          {"lab_address", "1 Gauge Street, Metrotown"},
          {"customer", "Acme Sensors Ltd"},
          {"customer_address", "5 Rue des Capteurs"},
          {"dut", {{"manufacturer", "Analog Devices"}, {"model", "ADXL335"}, {"serial", "SN-778"}}},
          {"equipment",
           {{{"instrument", "dmm-x"},
             {"description", "HP 34401A s/n 3146A00001"},
             {"asset_number", "A-101"},
             {"certificate_number", "DKD-K-12345-2026"},
             {"due_date", "2027-06-30"},
             {"budget_uses_certificate", true}},
            {{"instrument", "dmm-y"},
             {"description", "HP 34401A s/n 3146A00002"},
             {"asset_number", "A-102"},
             {"due_date", "2027-01-31"}}}}},
      "test");
}

// ---- The certificate and the draft -----------------------------------------------------------

TEST(ReportCertificate, WithoutABlockThePageIsADraftOnEveryPage) {
  const std::string html = legacy_page(nullptr);
  EXPECT_NE(html.find("DRAFT, not a certificate"), std::string::npos);
  EXPECT_NE(html.find("@top-left{content:\"DRAFT, not a certificate: run "), std::string::npos);
  EXPECT_NE(html.find("@bottom-right{content:\"page \" counter(page) \" of \" counter(pages)"),
            std::string::npos);
  EXPECT_EQ(html.find("<h1>Calibration certificate"), std::string::npos);
  // Still the statements a reader needs, and the annexes outside any <details> (they print).
  EXPECT_NE(html.find("relate only to the item calibrated"), std::string::npos);
  EXPECT_EQ(html.find("<details"), std::string::npos);
  EXPECT_NE(html.find("<section class='annex'><h2>Annex A"), std::string::npos);
}

TEST(ReportCertificate, WithABlockThePageCarriesEveryItemOf17025) {
  const CertificateBlock cert = lab_certificate();
  const std::string html = legacy_page(&cert);
  const std::string text = text_of(html);
  EXPECT_EQ(html.find("DRAFT"), std::string::npos);
  EXPECT_NE(html.find("<h1>Calibration certificate CAL-2026-0042</h1>"), std::string::npos);
  EXPECT_NE(html.find("@top-left{content:\"Calibration certificate CAL-2026-0042, revision 2\""),
            std::string::npos);
  EXPECT_NE(html.find("counter(page) \" of \" counter(pages)"), std::string::npos);
  EXPECT_NE(html.find("Not to be reproduced except in full."), std::string::npos);
  std::map<std::string, std::string> head;
  for (const Table& t : tables_of(html))
    for (const auto& row : t.rows)
      if (row.size() == 2) head.emplace(row[0], row[1]);
  EXPECT_EQ(head["certificate number"], "CAL-2026-0042");
  EXPECT_EQ(head["revision"], "2 (customer's address corrected)");
  EXPECT_EQ(head["date of issue"], "2026-12-24");
  EXPECT_EQ(head["laboratory"], "Example Metrology Lab 1 Gauge Street, Metrotown");
  EXPECT_EQ(head["customer"], "Acme Sensors Ltd 5 Rue des Capteurs");
  EXPECT_EQ(head["item calibrated"],
            "accelerometer: manufacturer Analog Devices, model ADXL335, serial SN-778");
  EXPECT_NE(head["date of calibration"].find("2026-"), std::string::npos);
  EXPECT_NE(head["method"].find("multiposition (tumble) test"), std::string::npos);
  EXPECT_EQ(head["authorized by"], "Dr. A. Quality, head of the laboratory");
  // The reference equipment: the certificate cited where the budget used it, the data-sheet
  // fallback labelled where there is none.
  bool with_certificate = false, fallback = false;
  for (const Table& t : tables_of(html))
    for (const auto& row : t.rows)
      if (row.size() == 6 && row[0] == "dmm-x") {
        with_certificate = row[2] == "A-101" && row[3] == "DKD-K-12345-2026" &&
                           row[4] == "2027-06-30" && row[5] == "the certificate's stated U and k";
      } else if (row.size() == 6 && row[0] == "dmm-y") {
        fallback = row[3] == "none on record" && row[5].rfind("data-sheet fallback", 0) == 0;
      }
  EXPECT_TRUE(with_certificate);
  EXPECT_TRUE(fallback);
  EXPECT_NE(html.find("<h2>Traceability</h2><p>The voltages are traceable to the SI volt"),
            std::string::npos);
  EXPECT_NE(text.find("shall not be reproduced except in full"), std::string::npos);
  EXPECT_NE(text.find("The results relate only to the item calibrated"), std::string::npos);
  // The conditions: not measured, the budget's declared value, the reference temperature.
  EXPECT_EQ(head["temperature"], "not recorded (no environment sensor on the bench)");
  EXPECT_NE(head["reference temperature"].find("the results hold at 20 degC"), std::string::npos);
  EXPECT_NE(head["temperature in the budget"].find("23.5 degC (u = 0.3 degC)"), std::string::npos);
}

TEST(ReportCertificate, TheLabsTextCannotBreakThePrintStyleOrThePage) {
  CertificateBlock cert = lab_certificate();
  cert.number = "X\"}</style><script>alert(1)</script>";
  cert.lab_name = "Lab \\ \"quoted\"";
  const std::string html = legacy_page(&cert);
  EXPECT_EQ(html.find("<script>"), std::string::npos);
  EXPECT_NE(html.find("Calibration certificate X\\\"}\\3C /style>\\3C script>"), std::string::npos);
  EXPECT_NE(html.find("@top-right{content:\"Lab \\\\ \\\"quoted\\\"\""), std::string::npos);
}

TEST(ReportCertificate, ABlockFromJsonNamesTheMemberThatIsWrong) {
  const auto error_of = [](const json& j) {
    try {
      certificate_block_from_json(j, "cert.json");
    } catch (const std::invalid_argument& e) {
      return std::string(e.what());
    }
    return std::string("no error");
  };
  json good{{"number", "N"}, {"issued_date", "2026-12-24"}, {"signatory", "S"}, {"lab_name", "L"}};
  EXPECT_EQ(error_of(good), "no error");
  json j = good;
  j.erase("signatory");
  EXPECT_EQ(error_of(j), "cert.json: /signatory: is required for a certificate");
  j = good;
  j["revision"] = 0;
  EXPECT_EQ(error_of(j), "cert.json: /revision: is not an integer >= 1");
  j = good;
  j["equipment"] = {{{"instrument", 7}}};
  EXPECT_EQ(error_of(j), "cert.json: /equipment/0/instrument: is not a string");
  j = good;
  j["dut"] = {{"colour", "red"}};
  EXPECT_EQ(error_of(j), "cert.json: /dut/colour: is not a member of a certificate block");
}

// ---- Every number as calibration.json holds it ----------------------------------------------

TEST(ReportCertificate, EveryBudgetNumberOnThePageIsCalibrationJsons) {
  const std::string html = legacy_page(nullptr);
  const json calibration = json::parse(slurp(legacy_dir / "calibration.json"));
  const std::vector<Table> tables = tables_of(html);
  std::size_t checked = 0;
  for (const char* axis : {"X", "Y", "Z"}) {
    for (const auto& [key, b] : calibration["axes"][axis]["tumble"]["uncertainty_budget"].items()) {
      if (!b.is_object() || !b.contains("contributions")) continue;
      SCOPED_TRACE(std::string(axis) + " " + key);
      const std::string caption = std::string("Axis ") + axis +
                                  ", tumble model (IEEE 1293): " + key + " (" +
                                  b["unit"].get<std::string>() + ")";
      const Table* table = nullptr;
      for (const Table& t : tables)
        if (t.caption == caption) table = &t;
      ASSERT_NE(table, nullptr) << caption;
      ASSERT_GE(table->rows.size(), b["contributions"].size() + 1);
      for (std::size_t i = 0; i < b["contributions"].size(); ++i) {
        const json& c = b["contributions"][i];
        const std::vector<std::string>& row = table->rows[i + 1];
        ASSERT_EQ(row.size(), 8u);
        EXPECT_EQ(row[0].rfind(c["source"].get<std::string>(), 0), 0u) << row[0];
        EXPECT_EQ(row[1], c["type"]);
        EXPECT_EQ(row[3], c_format("%.3g", c["value"]));
        const double sensitivity = c["sensitivity"];
        EXPECT_EQ(row[5], sensitivity == 0 ? "0" : c_format("%.4g", sensitivity));
        EXPECT_EQ(row[6], c_format("%.3g", c["contribution"]));
        EXPECT_EQ(row[7], c["dof"].is_null() ? "\xE2\x88\x9E"
                          : c["dof"].get<double>() > 1e4
                              ? "\xE2\x88\x9E"
                              : c_format(c["dof"].get<double>() < 100 ? "%.3g" : "%.0f", c["dof"]));
        ++checked;
      }
      const std::vector<std::string>& sum = table->rows[b["contributions"].size() + 1];
      EXPECT_EQ(sum[1], c_format("%.3g", b["combined"]));
      // nu_eff above the bound is infinite (bias_v's 170776 here).
      const double dof = b["dof"].is_null() ? 1e300 : b["dof"].get<double>();
      EXPECT_EQ(sum[2], dof > 1e4 ? "\xE2\x88\x9E" : c_format(dof < 100 ? "%.3g" : "%.0f", dof));
      const std::string result = b["rounded"]["value"].get<std::string>() + " \xC2\xB1 " +
                                 b["rounded"]["U"].get<std::string>();
      const std::string k_row = table->rows[b["contributions"].size() + 2][0];
      EXPECT_NE(k_row.find("k = " + c_format("%.2f", b["k"])), std::string::npos) << k_row;
      EXPECT_NE(k_row.find("U = " + c_format("%.3g", b["U"])), std::string::npos) << k_row;
      EXPECT_NE(k_row.find(result), std::string::npos) << k_row;
      // The results table with k and its reason.
      bool in_results = false;
      for (const Table& t : tables)
        for (const auto& row : t.rows)
          in_results = in_results || (row.size() == 5 && row[1] == key && row[2] == result &&
                                      row[0].rfind(std::string("Axis ") + axis, 0) == 0 &&
                                      row[4].rfind("k = " + c_format("%.2f", b["k"]), 0) == 0 &&
                                      row[4].find("at 95 %") != std::string::npos);
      EXPECT_TRUE(in_results);
    }
  }
  EXPECT_GE(checked, 60u);
  // The annex: every number by its pointer, %.10g.
  std::map<std::string, std::string> annex;
  for (const Table& t : tables)
    for (const auto& row : t.rows)
      if (row.size() == 2 && !row[0].empty() && row[0][0] == '/') annex[row[0]] = row[1];
  std::size_t numbers = 0;
  const std::function<void(const json&, const std::string&)> walk = [&](const json& j,
                                                                        const std::string& p) {
    if (j.is_object()) {
      for (const auto& [k, v] : j.items()) walk(v, p + "/" + k);
    } else if (j.is_array()) {
      for (std::size_t i = 0; i < j.size(); ++i) walk(j[i], p + "/" + std::to_string(i));
    } else if (j.is_number()) {
      ++numbers;
      EXPECT_EQ(annex[p], c_format("%.10g", j.get<double>())) << p;
    }
  };
  walk(calibration, "");
  EXPECT_GT(numbers, 300u);
}

TEST(ReportCertificate, TheSmallerItemsOfIssue23) {
  const std::string html = legacy_page(nullptr);
  const std::vector<Table> tables = tables_of(html);
  // The uncertainty inputs as a table, not as JSON.
  EXPECT_EQ(html.find("{&quot;levelling"), std::string::npos);
  EXPECT_EQ(html.find("{\"levelling"), std::string::npos);
  bool levelling_row = false;
  for (const Table& t : tables)
    for (const auto& row : t.rows)
      levelling_row = levelling_row || (row.size() == 3 && row[0] == "levelling" &&
                                        row[1] == "bound_deg" && row[2] == "0.02");
  EXPECT_TRUE(levelling_row);
  // No table shows a U beside a fit-only u.
  for (const Table& t : tables) {
    bool u_expanded = false, fit_only = false;
    for (const auto& row : t.rows)
      for (const std::string& cell : row) {
        u_expanded = u_expanded || cell.find("\xC2\xB1") != std::string::npos;
        fit_only = fit_only || cell.find("fit only") != std::string::npos;
      }
    EXPECT_FALSE(u_expanded && fit_only) << t.caption;
  }
  // Smelko's published values only in their own table, labelled as another sensor's: not in
  // the paper's Tables 1 and 2 beside this sensor's values.
  bool published_apart = false;
  for (const Table& t : tables) {
    std::set<std::string> cells;
    for (const auto& row : t.rows) cells.insert(row.begin(), row.end());
    const bool published = cells.count("8.58") && cells.count("1.58") && cells.count("8.47");
    if (t.caption.rfind("Table ", 0) == 0) {
      EXPECT_FALSE(published) << t.caption;
      for (const std::string& cell : cells) EXPECT_EQ(cell.find("Smelko"), std::string::npos);
    }
    if (published) {
      published_apart = t.caption.find("not comparable") != std::string::npos;
    }
  }
  EXPECT_TRUE(published_apart);
}

}  // namespace
}  // namespace calbench::daemon::testing
