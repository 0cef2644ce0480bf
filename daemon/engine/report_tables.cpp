// report.html's tables of the calibration: the results per axis with U and k (GUM 7.2.6), the
// paper's Tables 1 and 2 beside the models, the uncertainty budgets, the three-axis and norm
// models, and the annex of every number by its JSON pointer.
#include <algorithm>
#include <ostream>
#include <span>
#include <sstream>
#include <stdexcept>

#include "calbench/calibration/result_json.hpp"
#include "calbench/calibration/uncertainty.hpp"
#include "calbench/jsonio/text.hpp"
#include "report_parts.hpp"

namespace calbench::daemon::report {
namespace {

using calibration::AxisCalibration;
using calibration::CalibrationResult;
using calibration::MatrixFit;
using calibration::ModelCheck;
using calibration::ParameterBudget;
using calibration::TumbleBudget;
using calibration::TumbleFit;
using calibration::TumbleParameter;
using nlohmann::json;

std::string axis_name(calibration::Axis axis) { return std::string(1, calibration::name_of(axis)); }

// The cells of values: with a budget "value +/- U (k = ...)" rounded by GUM 7.2.6; without
// one the value alone (rounded to its fit-only u), marked, its fit-only u (k = 1) kept for a
// table of its own: a standard uncertainty of the fit alone is never printed beside a U.
class ValueCells {
 public:
  std::string cell(const json* budget, const std::optional<double>& value,
                   const std::optional<double>& fit_u, const std::string& label) {
    if (!value) return "<td>not determined</td>";
    if (budget)
      return "<td>" + budget_value_cell(*budget) +
             " <small>(k = " + fmt(budget->value("k", 2.0), "%.2f") + ")</small></td>";
    if (fit_u) {
      const auto r = calibration::round_gum(*value, *fit_u);
      fit_only_.push_back({label, r.value, r.uncertainty});
      return "<td>" + r.value + "<sup>u</sup></td>";
    }
    return "<td>" + fmt(*value) + "</td>";
  }
  // The fit-only standard uncertainties of the cells so far, in a table of their own.
  void write_fit_only(std::ostream& h, const std::string& caption) {
    if (fit_only_.empty()) return;
    h << "<table class='fit-only'><caption>" << escape(caption)
      << ": <sup>u</sup> values without an uncertainty budget, with the standard uncertainty of "
         "the fit alone (k = 1, not an expanded uncertainty)</caption><tr><th>value</th>"
         "<th>estimate</th><th>u (fit only, k = 1)</th></tr>";
    for (const FitOnly& f : fit_only_)
      h << "<tr><td class='l'>" << escape(f.label) << "</td><td>" << f.value << "</td><td>" << f.u
        << "</td></tr>";
    h << "</table>";
    fit_only_.clear();
  }

 private:
  struct FitOnly {
    std::string label, value, u;
  };
  std::vector<FitOnly> fit_only_;
};

// calibration.json's uncertainty_budget at `path` (object keys), then its quantity `key`.
const json* budget_at(const json& cal, std::initializer_list<std::string_view> path,
                      std::string_view key) {
  const json* j = &cal;
  for (std::string_view p : path) {
    if (!j->is_object()) return nullptr;
    const auto it = j->find(std::string(p));
    if (it == j->end()) return nullptr;
    j = &*it;
  }
  const auto ub = j->is_object() ? j->find("uncertainty_budget") : j->end();
  return j->is_object() && ub != j->end() ? budget_in(*ub, key) : nullptr;
}

std::string plain_cell(const std::optional<double>& v, const char* pattern = "%.6g") {
  if (!v) return "<td>&ndash;</td>";
  return "<td>" + fmt(*v, pattern) + "</td>";
}

std::string verdict(const std::optional<ModelCheck>& check) {
  if (!check) return "not checked";
  const calibration::LackOfFit& l = check->lack_of_fit;
  if (!shown(l.p_value)) return escape(l.basis);
  const std::string p = fmt(*l.p_value, "%.3g");
  const std::string stat = fmt(l.statistic, "%.3g");
  return l.rejected ? "<span class='rejected'>rejected</span> (reduced &chi;&sup2; " + stat +
                          ", p = " + p + ")"
                    : "fits (reduced &chi;&sup2; " + stat + ", p = " + p + ")";
}

const TumbleParameter& term(std::string_view key) {
  for (const TumbleParameter& t : calibration::tumble_parameters)
    if (t.key == key) return t;
  throw std::logic_error("report: no tumble parameter " + std::string(key));
}

// The cell of one tumble parameter: "not determined" without a tumble fit.
std::string tumble_cell(ValueCells& cells, const json& cal, const AxisCalibration& axis,
                        const TumbleParameter& t) {
  if (!axis.tumble) return cells.cell(nullptr, std::nullopt, std::nullopt, "");
  const std::string axis_key = axis_name(axis.axis);
  return cells.cell(budget_at(cal, {"axes", axis_key, "tumble"}, t.key),
                    shown(value_of(*axis.tumble, t.value)),
                    shown(value_of(axis.tumble->uncertainty, t.uncertainty)),
                    "axis " + axis_key + " tumble " + std::string(t.key));
}

// The paper's Tables 1 (additive constants) and 2 (multiplicative constants) per axis, beside
// what the better models give for the same quantity: the tumble model's 0 g output K1 K0 and
// K1, the three-axis models' offset and diagonal sensitivity, the norm model's bias and scale,
// each with U where its model has a budget. The values Smelko et al. publish for their own
// sensor follow in a table of their own: another device, not comparable with this one.
std::string paper_tables(const CalibrationResult& cal, const json& cal_json) {
  const double published[2][3] = {{8.58, 8.47, 8.65}, {1.58, 1.62, 1.66}};
  std::ostringstream h;
  ValueCells cells;
  for (int table = 0; table < 2; ++table) {
    const bool additive = table == 0;
    h << "<table><caption>Table " << table + 1 << ": "
      << (additive ? "additive constant (output at 0 g), V" : "multiplicative constant, V/g")
      << "</caption><tr><th>axis</th><th>paper's method (eq. " << (additive ? 3 : 6)
      << ")</th><th>tumble model</th><th>linear matrix model</th><th>matrix model, second "
         "order</th><th>gravity-norm model</th></tr>";
    for (int c = 0; c < 3; ++c) {
      const auto& axis = cal.axes[std::size_t(c)];
      const std::string xyz(1, "xyz"[c]), axis_key(1, char('X' + c));
      const auto matrix_cell = [&](const std::optional<MatrixFit>& m, const char* model) {
        if (!m) return std::string("<td>&ndash;</td>");
        return additive ? cells.cell(budget_at(cal_json, {model}, "offset_" + xyz + "_v"),
                                     shown(m->offset_v[c]), shown(m->offset_uncertainty_v[c]),
                                     std::string(model) + " offset_v " + xyz)
                        : cells.cell(
                              budget_at(cal_json, {model}, "sensitivity_" + xyz + xyz + "_v_per_g"),
                              shown(m->sensitivity_v_per_g[c][c]),
                              shown(m->sensitivity_uncertainty_v_per_g[c][c]),
                              std::string(model) + " sensitivity_v_per_g " + xyz + xyz);
      };
      const std::optional<double> paper =
          axis && axis->paper
              ? shown(additive ? axis->paper->additive_v : axis->paper->multiplicative_v_per_g)
              : std::nullopt;
      const json* paper_budget = budget_at(cal_json, {"axes", axis_key, "paper"},
                                           additive ? "additive_v" : "multiplicative_v_per_g");
      const json* norm_budget =
          budget_at(cal_json, {"norm"}, additive ? "bias_" + xyz : "scale_" + xyz + "_per_g");
      h << "<tr><th>" << axis_key << "</th>"
        << (paper_budget ? cells.cell(paper_budget, paper, std::nullopt, "")
                         : plain_cell(paper, "%.5f"))
        << (axis && axis->tumble ? tumble_cell(cells, cal_json, *axis,
                                               term(additive ? "bias_v" : "scale_factor_v_per_g"))
                                 : std::string("<td>&ndash;</td>"))
        << matrix_cell(cal.matrix, "matrix") << matrix_cell(cal.matrix_extended, "matrix_extended")
        << (!cal.norm ? std::string("<td>&ndash;</td>")
            : norm_budget
                ? cells.cell(norm_budget,
                             shown(additive ? cal.norm->bias[c] : cal.norm->scale_per_g[c]),
                             std::nullopt, "")
                : plain_cell(shown(additive ? cal.norm->bias[c] : cal.norm->scale_per_g[c]),
                             "%.6f"))
        << "</tr>";
    }
    h << "</table>";
  }
  cells.write_fit_only(h, "Tables 1 and 2");
  h << "<p>The paper's additive constant (eq. 3, the mean over a turn) contains K1 K2 / 2 and is "
       "not the output at 0 g; its multiplicative constant (eq. 6, half the peak-to-peak) is "
       "biased by misalignment and K3. The tumble model separates those terms.</p>"
       "<table class='published'><caption>For orientation only: what Smelko et al. publish for "
       "their own sensor (another device on another bench; not results of this item and not "
       "comparable with them)</caption><tr><th>axis</th><th>additive constant, V</th>"
       "<th>multiplicative constant, V/g</th></tr>";
  for (int c = 0; c < 3; ++c)
    h << "<tr><th>" << char('X' + c) << "</th><td>" << fmt(published[0][c], "%.2f") << "</td><td>"
      << fmt(published[1][c], "%.2f") << "</td></tr>";
  h << "</table>";
  return std::move(h).str();
}

// `trusted`: the model the checks say to trust ("" for none); `key` the model's key in
// calibration.json.
std::string matrix_section(const std::string& title, const MatrixFit& m,
                           const std::optional<ModelCheck>& check, const std::string& trusted,
                           const std::string& key, const json& cal_json) {
  std::ostringstream h;
  ValueCells cells;
  const bool budgeted = budget_at(cal_json, {key}, "offset_x_v") != nullptr;
  h << "<h3>" << title
    << (trusted == key ? " <span class='trusted'>(the model to trust)</span>" : "") << "</h3><p>"
    << m.positions << " positions, residual RMS " << fmt(m.residual_rms_g, "%.3g")
    << " g; lack of fit: " << verdict(check) << ". "
    << (budgeted ? "Values &plusmn; U (95 %) with k, from the model's uncertainty budget."
                 : "No uncertainty budget: the values alone, their fit-only u in the table below.")
    << "</p><table><tr><th></th><th>offset, V</th>"
    << "<th>S x, V/g</th><th>S y, V/g</th><th>S z, V/g</th>"
    << (m.extended ? "<th>K2, g/g&sup2;</th>" : "") << "</tr>";
  for (std::size_t c = 0; c < 3; ++c) {
    const std::string row(1, "xyz"[c]);
    h << "<tr><th>u_" << row << "</th>"
      << cells.cell(budget_at(cal_json, {key}, "offset_" + row + "_v"), shown(m.offset_v[c]),
                    shown(m.offset_uncertainty_v[c]), key + " offset_v " + row);
    for (std::size_t k = 0; k < 3; ++k) {
      const std::string rc = row + "xyz"[k];
      h << cells.cell(budget_at(cal_json, {key}, "sensitivity_" + rc + "_v_per_g"),
                      shown(m.sensitivity_v_per_g[c][k]),
                      shown(m.sensitivity_uncertainty_v_per_g[c][k]),
                      key + " sensitivity_v_per_g " + rc);
    }
    if (m.extended)
      h << cells.cell(budget_at(cal_json, {key}, "k2_" + row + "_g_per_g2"),
                      shown(m.k2_g_per_g2[c]), shown(m.k2_uncertainty_g_per_g2[c]),
                      key + " k2_g_per_g2 " + row);
    h << "</tr>";
  }
  h << "</table>";
  cells.write_fit_only(h, title);
  bool first = true;
  for (std::size_t c = 0; c < 3; ++c)
    for (const calibration::SecondOrderTerm& t : m.second_order[c]) {
      const auto r = calibration::round_gum(t.coefficient_v, t.uncertainty_v);
      h << (first ? "<p>Second-order terms (u: the fit's alone, k = 1): " : "; ") << "u_"
        << "xyz"[c] << ": " << escape(calibration::second_order_term_name(t)) << " " << r.value
        << " (u " << r.uncertainty << ") V/g&sup2;";
      first = false;
    }
  if (!first) h << ".</p>";
  if (check && !check->outliers.empty()) {
    h << "<p class='rejected'>Flagged outliers (kept in the fit):";
    for (const calibration::Outlier& o : check->outliers)
      h << " position " << o.position << " " << escape(o.channel) << " "
        << fmt(o.residual_v * 1e6, "%.0f") << " uV;";
    h << "</p>";
  }
  return std::move(h).str();
}

}  // namespace

void write_marks(std::ostream& h, const CalibrationResult& cal) {
  if (cal.partial)
    h << "<p class='partial'><strong>partial: " << cal.partial->positions_used << " of "
      << cal.partial->positions_planned
      << " positions</strong> (the run did not complete its plan)</p>";
  if (!cal.not_computed.empty()) {
    h << "<ul class='not-computed'>";
    for (const calibration::NotComputed& n : cal.not_computed)
      h << "<li>not computed: " << escape(n.what) << ": " << escape(n.reason) << "</li>";
    h << "</ul>";
  }
}

void write_results(std::ostream& h, const CalibrationResult& cal, const json& cal_json) {
  h << "<h2>Results</h2><p>Values &plusmn; expanded uncertainty U (about 95 %, coverage factor "
       "k stated with each value below); g is the local gravity";
  for (const auto& axis : cal.axes)
    if (axis && axis->tumble && axis->budget) {
      h << ", " << fmt(axis->budget->local_gravity_m_s2, "%.7g") << " m/s&sup2; ("
        << escape(axis->budget->gravity_source) << ")";
      break;
    }
  h << ".</p><table><tr><th>axis</th><th>additive (eq. 3), V</th><th>multiplicative (eq. 6), "
       "V/g</th><th>scale factor K1, V/g</th><th>K1, V/(m/s&sup2;)</th><th>bias K1&middot;K0, "
       "V</th><th>K0, g</th><th>K2, g/g&sup2;</th><th>K3, g/g&sup3;</th><th>d_p, rad</th>"
       "<th>d_o, rad</th><th>K_ip, g/g&sup2;</th><th>residual RMS, V</th><th>lack of fit</th>"
       "</tr>";
  bool any_axis = false;
  ValueCells cells;
  for (const auto& axis : cal.axes) {
    if (!axis) continue;
    any_axis = true;
    const std::string axis_key = axis_name(axis->axis);
    const TumbleFit* t = axis->tumble ? &*axis->tumble : nullptr;
    const json* si =
        t ? budget_at(cal_json, {"axes", axis_key, "tumble"}, "scale_factor_v_per_m_s2") : nullptr;
    const auto paper_cell = [&](const char* key, double v) {
      const json* b = budget_at(cal_json, {"axes", axis_key, "paper"}, key);
      return b ? cells.cell(b, shown(v), std::nullopt, "") : plain_cell(shown(v), "%.5f");
    };
    h << "<tr><th>" << axis_key << "</th>"
      << (axis->paper ? paper_cell("additive_v", axis->paper->additive_v) : "<td>&ndash;</td>")
      << (axis->paper ? paper_cell("multiplicative_v_per_g", axis->paper->multiplicative_v_per_g)
                      : "<td>&ndash;</td>")
      << tumble_cell(cells, cal_json, *axis, term("scale_factor_v_per_g"))
      << (si ? cells.cell(si, shown(si->value("value", 0.0)), std::nullopt, "")
             : "<td>&ndash;</td>");
    // K1 and its SI column stand first; the other parameters follow in the table's order.
    for (const TumbleParameter& p : std::span(calibration::tumble_parameters).subspan(1))
      h << tumble_cell(cells, cal_json, *axis, p);
    h << plain_cell(t ? shown(t->residual_rms_v) : std::nullopt, "%.3g") << "<td>"
      << (t ? verdict(axis->tumble_check) : "&ndash;") << "</td></tr>";
  }
  h << "</table>";
  cells.write_fit_only(h, "Results");
  write_coverage_factors(h, cal_json);
  for (const auto& axis : cal.axes) {
    if (!axis || !axis->tumble || !axis->tumble->pendulous_direction) continue;
    const TumbleFit& t = *axis->tumble;
    const calibration::Vector3& d = *t.pendulous_direction;
    h << "<p>Axis " << axis_name(axis->axis) << ": pendulous direction (" << fmt(d[0], "%.3f")
      << ", " << fmt(d[1], "%.3f") << ", " << fmt(d[2], "%.3f") << "); " << t.positions
      << " positions, harmonics up to " << t.harmonics_resolved << ", " << t.degrees_of_freedom
      << " dof.</p>";
  }
  if (any_axis)
    h << "<h2>The paper's Tables 1 and 2 beside the models</h2>" << paper_tables(cal, cal_json);
}

void write_three_axis_and_norm(std::ostream& h, const CalibrationResult& cal,
                               const json& cal_json) {
  if (cal.matrix || cal.matrix_extended) {
    // The verdict goes with the linear model: without it there is none to show.
    const std::string trusted = cal.matrix ? cal.trusted_three_axis_model : "";
    h << "<h2>Three-axis models</h2><p>Verdict: "
      << (!trusted.empty() ? "trust <b>" + escape(trusted) + "</b>: "
                           : std::string("<span class='rejected'>no model to trust</span>: "))
      << escape(cal.matrix ? cal.trust_reason : "") << ".</p>";
    if (cal.matrix)
      h << matrix_section("Three-axis linear model (12 parameters)", *cal.matrix, cal.matrix_check,
                          trusted, "matrix", cal_json);
    if (cal.matrix_extended)
      h << matrix_section("Three-axis model with second-order terms", *cal.matrix_extended,
                          cal.matrix_extended_check, trusted, "matrix_extended", cal_json);
  }
  if (cal.norm) {
    const calibration::NormFit& n = *cal.norm;
    ValueCells cells;
    const bool budgeted = budget_at(cal_json, {"norm"}, "bias_x") != nullptr;
    h << "<h2>Gravity-norm model (9 parameters)</h2><p>residual RMS "
      << fmt(n.residual_rms_g, "%.3g") << " g over " << n.positions << " positions, "
      << n.iterations << " iterations"
      << (budgeted ? "; values &plusmn; U (95 %) with k from the model's budget"
                   : " (no uncertainties: the model ignores the platform angles)")
      << "</p><table><tr><th></th><th>x</th><th>y</th><th>z</th></tr><tr><th>bias, V</th>";
    for (std::size_t c = 0; c < 3; ++c) {
      const json* b = budget_at(cal_json, {"norm"}, std::string("bias_") + "xyz"[c]);
      h << (b ? cells.cell(b, shown(n.bias[c]), std::nullopt, "")
              : plain_cell(shown(n.bias[c]), "%.6f"));
    }
    h << "</tr><tr><th>scale, V/g</th>";
    for (std::size_t c = 0; c < 3; ++c) {
      const json* b = budget_at(cal_json, {"norm"}, std::string("scale_") + "xyz"[c] + "_per_g");
      h << (b ? cells.cell(b, shown(n.scale_per_g[c]), std::nullopt, "")
              : plain_cell(shown(n.scale_per_g[c]), "%.6f"));
    }
    h << "</tr></table><p>misalignment yz " << fmt(n.misalignment_rad.yz, "%.3e") << ", zy "
      << fmt(n.misalignment_rad.zy, "%.3e") << ", zx " << fmt(n.misalignment_rad.zx, "%.3e")
      << " rad</p>";
  }
}

void write_annex_rows(std::ostream& h, std::string_view calibration_text) {
  // The numbers as calibration.json holds them, in its order: a walk over the text, no tree of
  // the per-position residuals made.
  jsonio::for_each_number(calibration_text, [&](const std::string& pointer, double value) {
    h << "<tr><td class='l'>";
    write_escaped(h, pointer);
    h << "</td><td>" << fmt(value, "%.10g") << "</td></tr>";
  });
}

}  // namespace calbench::daemon::report
