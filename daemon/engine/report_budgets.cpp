// report.html's uncertainty budgets, rendered from calibration.json's shape (docs/file-formats.md
// "uncertainty_budget"): every model's budget the same way, whichever models have one, and the
// bench's declared uncertainty inputs as a table.
#include <ostream>
#include <sstream>
#include <string>
#include <vector>

#include "calbench/calibration/uncertainty.hpp"
#include "report_parts.hpp"

namespace calbench::daemon::report {
namespace {

using nlohmann::json;

// Above this nu_eff the t quantile is 1.960 to four digits: printed as infinite.
constexpr double dof_shown_infinite_above = 1e4;

std::optional<double> number_at(const json& j, const char* key) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_number()) return std::nullopt;
  return shown(it->get<double>());
}

std::string text_at(const json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : std::string();
}

bool flag_at(const json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_boolean() && it->get<bool>();
}

// A dof as the budget holds it: null (or dof_infinite) is infinite, and so is one above the
// bound.
std::string dof_cell_text(const json& holder) {
  const std::optional<double> dof = number_at(holder, "dof");
  if (!dof || flag_at(holder, "dof_infinite") || *dof > dof_shown_infinite_above) return "&infin;";
  return fmt(*dof, *dof < 100 ? "%.3g" : "%.0f");
}

std::string number_cell(const std::optional<double>& v, const char* pattern) {
  return v ? "<td>" + fmt(*v, pattern) + "</td>" : std::string("<td>&ndash;</td>");
}

// The model a budget belongs to, from its pointer in calibration.json.
std::string model_title(const std::string& pointer) {
  if (pointer.rfind("/axes/", 0) == 0 && pointer.size() > 7) {
    const std::string axis = pointer.substr(6, 1);
    const std::string model = pointer.substr(8);
    if (model == "tumble") return "Axis " + axis + ", tumble model (IEEE 1293)";
    if (model == "paper") return "Axis " + axis + ", the paper's constants (eq. 3, eq. 6)";
    return "Axis " + axis + ", " + model;
  }
  if (pointer == "/matrix") return "Three-axis linear model (12 parameters)";
  if (pointer == "/matrix_extended") return "Three-axis model with second-order terms";
  if (pointer == "/norm") return "Gravity-norm model";
  return pointer.empty() ? std::string("calibration") : pointer.substr(1);
}

// Every object under the key "uncertainty_budget", with the pointer of the object holding it.
void find_budgets(const json& j, const std::string& pointer,
                  std::vector<std::pair<std::string, const json*>>& out) {
  if (!j.is_object()) return;
  for (const auto& [key, value] : j.items()) {
    if (key == "uncertainty_budget" && value.is_object())
      out.emplace_back(pointer, &value);
    else if (value.is_object())
      find_budgets(value, pointer + "/" + key, out);
  }
}

void write_contribution(std::ostream& h, const json& c) {
  const bool counted = !c.contains("counted") || flag_at(c, "counted");
  const bool in_type_a = flag_at(c, "in_type_a");
  const std::optional<double> sensitivity = number_at(c, "sensitivity");
  h << "<tr" << (counted ? "" : " class='uncounted'") << "><td class='l'>"
    << escape(text_at(c, "source"))
    << (in_type_a ? " (in Type A: shown, not counted)"
        : counted ? ""
                  : " (shown, not counted)")
    << "</td><td>" << escape(text_at(c, "type")) << "</td><td>"
    << escape(text_at(c, "distribution")) << "</td>" << number_cell(number_at(c, "value"), "%.3g")
    << "<td>" << escape(text_at(c, "unit"))
    << "</td>"
    // A coefficient zero by construction is written 0 (exactly) and printed so.
    << (sensitivity && *sensitivity == 0 ? std::string("<td>0</td>")
                                         : number_cell(sensitivity, "%.4g"))
    << number_cell(number_at(c, "contribution"), "%.3g") << "<td>" << dof_cell_text(c)
    << "</td></tr>";
}

void write_budget_table(std::ostream& h, const std::string& title, const std::string& key,
                        const json& b) {
  h << "<table class='budget'><caption>" << escape(title) << ": " << escape(key) << " ("
    << escape(text_at(b, "unit")) << ")</caption><tr><th>source</th><th>type</th>"
    << "<th>distribution</th><th>u(x<sub>i</sub>)</th><th>unit</th><th>c<sub>i</sub></th>"
    << "<th>u<sub>i</sub>(y)</th><th>&nu;<sub>i</sub></th></tr>";
  if (const auto it = b.find("contributions"); it != b.end() && it->is_array())
    for (const json& c : *it)
      if (c.is_object()) write_contribution(h, c);
  h << "<tr class='sum'><td class='l' colspan='6'>combined standard uncertainty u<sub>c</sub>, "
    << "effective dof (Welch-Satterthwaite)</td>" << number_cell(number_at(b, "combined"), "%.3g")
    << "<td>" << dof_cell_text(b) << "</td></tr><tr class='sum'><td class='l' colspan='8'>"
    << coverage_reason(b) << ": U = " << fmt(number_at(b, "U").value_or(0), "%.3g")
    << ", result <b>" << budget_value_cell(b) << "</b> " << escape(text_at(b, "unit"))
    << "</td></tr>";
  if (const auto mc = b.find("monte_carlo"); mc != b.end() && mc->is_object()) {
    const json& m = *mc;
    h << "<tr class='sum'><td class='l' colspan='8'>Monte Carlo (JCGM 101), "
      << fmt(number_at(m, "trials").value_or(0), "%.0f")
      << " trials: u = " << fmt(number_at(m, "u").value_or(0), "%.3g") << ", 95 % interval ["
      << fmt(number_at(m, "low_95").value_or(0), "%.10g") << ", "
      << fmt(number_at(m, "high_95").value_or(0), "%.10g") << "]: "
      << (flag_at(m, "agrees_with_lpu")
              ? "agrees with the law of propagation"
              : "<span class='rejected'>disagrees with the law of propagation</span>")
      << "</td></tr>";
  }
  h << "</table>";
}

}  // namespace

const json* budget_in(const json& uncertainty_budget, std::string_view key) {
  if (!uncertainty_budget.is_object()) return nullptr;
  const auto it = uncertainty_budget.find(std::string(key));
  if (it == uncertainty_budget.end() || !it->is_object()) return nullptr;
  const auto contributions = it->find("contributions");
  if (contributions == it->end() || !contributions->is_array() || !it->contains("U"))
    return nullptr;
  return &*it;
}

std::string budget_value_cell(const json& b) {
  const auto rounded = b.find("rounded");
  if (rounded != b.end() && rounded->is_object())
    return text_at(*rounded, "value") + " &plusmn; " + text_at(*rounded, "U");
  const auto r =
      calibration::round_gum(number_at(b, "value").value_or(0), number_at(b, "U").value_or(0));
  return r.value + " &plusmn; " + r.uncertainty;
}

std::string coverage_reason(const json& b) {
  const std::string k = fmt(number_at(b, "k").value_or(2), "%.2f");
  const std::string basis = text_at(b, "k_basis");
  const std::string dof = dof_cell_text(b);
  const double p = number_at(b, "coverage_probability").value_or(0.95) * 100;
  if (basis.rfind("t distribution", 0) == 0)
    return "k = " + k + " from &nu;<sub>eff</sub> = " + dof + " at " + fmt(p, "%.0f") +
           " % (t distribution, Welch-Satterthwaite)";
  return "k = " + k + " at " + fmt(p, "%.0f") + " % from the " + escape(basis) +
         " (a rectangular term weighs; &nu;<sub>eff</sub> = " + dof + ", the t quantile alone " +
         fmt(number_at(b, "k_t").value_or(2), "%.2f") + ")";
}

void write_coverage_factors(std::ostream& h, const json& calibration) {
  std::vector<std::pair<std::string, const json*>> budgets;
  find_budgets(calibration, "", budgets);
  std::ostringstream rows;
  for (const auto& [pointer, ub] : budgets)
    for (const auto& [key, value] : ub->items())
      if (const json* b = budget_in(*ub, key))
        rows << "<tr><td class='l'>" << escape(model_title(pointer)) << "</td><td class='l'>"
             << escape(key) << "</td><td>" << budget_value_cell(*b) << "</td><td class='l'>"
             << escape(text_at(*b, "unit")) << "</td><td class='l'>" << coverage_reason(*b)
             << "</td></tr>";
  if (rows.view().empty()) return;
  h << "<table class='coverage'><caption>Results with their expanded uncertainty U, the "
       "coverage factor k and its reason</caption><tr><th>model</th><th>quantity</th>"
       "<th>value &plusmn; U</th><th>unit</th><th>k</th></tr>"
    << rows.view() << "</table>";
}

void write_budgets(std::ostream& h, const json& calibration) {
  std::vector<std::pair<std::string, const json*>> budgets;
  find_budgets(calibration, "", budgets);
  std::ostringstream tables;
  for (const auto& [pointer, ub] : budgets)
    for (const auto& [key, value] : ub->items())
      if (const json* b = budget_in(*ub, key))
        write_budget_table(tables, model_title(pointer), key, *b);
  if (tables.view().empty()) return;
  h << "<h2>Uncertainty budgets</h2><p>Per quantity: each input's standard uncertainty "
       "u(x<sub>i</sub>), its sensitivity coefficient c<sub>i</sub> and contribution "
       "u<sub>i</sub>(y) = |c<sub>i</sub>| u(x<sub>i</sub>); a row in grey is shown for "
       "information and not counted (in Type A: the effect is already inside the Type A term). "
       "&nu; above 10<sup>4</sup> is printed &infin;.</p>"
    << tables.view();
}

void write_uncertainty_inputs(std::ostream& h, const json& run) {
  // The meters' certificates, where they replace the data sheet's accuracy (run.json equipment).
  for (const CertificateEquipment& e : equipment_of_run_json(run))
    if (e.budget_uses_certificate) {
      h << "<tr><th>meter accuracy in the budget</th><td class='l'>the meters' calibration "
           "certificates' stated U and k for the gain and offset (see Reference equipment); the "
           "data sheet for the linearity, noise adder, resolution and autozero</td></tr>";
      break;
    }
  const json* inputs = nullptr;
  if (const auto bench = run.find("bench"); bench != run.end() && bench->is_object())
    if (const auto it = bench->find("uncertainty_inputs");
        it != bench->end() && it->is_object() && !it->empty())
      inputs = &*it;
  if (!inputs) {
    h << "<tr><th>uncertainty inputs</th><td class='l'>not declared in the bench config: the "
         "34401A's 1-year specifications (data sheet), standard gravity</td></tr>";
    return;
  }
  h << "<tr><th>uncertainty inputs</th><td class='l'>declared in the bench config "
       "(uncertainty_inputs):<table class='inputs'><tr><th>input</th><th>member</th>"
       "<th>value</th></tr>";
  for (const auto& [section, value] : inputs->items()) {
    if (!value.is_object()) {
      h << "<tr><td class='l'>" << escape(section) << "</td><td></td><td class='l'>"
        << escape(value.is_string() ? value.get<std::string>() : value.dump()) << "</td></tr>";
      continue;
    }
    for (const auto& [member, v] : value.items())
      h << "<tr><td class='l'>" << escape(section) << "</td><td class='l'>" << escape(member)
        << "</td><td class='l'>" << escape(v.is_string() ? v.get<std::string>() : v.dump())
        << "</td></tr>";
  }
  h << "</table></td></tr>";
}

}  // namespace calbench::daemon::report
