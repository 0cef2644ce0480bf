#include "calbench/calibration/result_json.hpp"

#include <algorithm>
#include <array>
#include <cmath>
#include <memory>
#include <nlohmann/json.hpp>
#include <stdexcept>
#include <string_view>
#include <utility>
#include <vector>

namespace calbench::calibration {
namespace {

using nlohmann::json;

json optional_json(const std::optional<double>& v) { return v ? json(*v) : json(nullptr); }

json vector_json(const Vector3& v) { return json::array({v[0], v[1], v[2]}); }
json matrix_json(const Matrix3& m) {
  return json::array({vector_json(m[0]), vector_json(m[1]), vector_json(m[2])});
}

// One entry of a tumble's "residuals" array, as the tree and as text: its members in the order
// a json object (a std::map) holds and dumps them, so that both come from this one list.
struct ResidualMember {
  std::string_view key;
  const std::vector<double> TumbleFit::*values;
};
constexpr ResidualMember residual_members[] = {{"angle_deg", &TumbleFit::angle_deg},
                                               {"output_v", &TumbleFit::output_v},
                                               {"residual_v", &TumbleFit::residual_v}};
static_assert(std::ranges::is_sorted(residual_members, {}, &ResidualMember::key),
              "write_residuals writes the members in this order, dump() in sorted order");

json residuals_json(const TumbleFit& t) {
  json residuals = json::array();
  for (std::size_t i = 0; i < t.angle_deg.size(); ++i) {
    json entry = json::object();
    for (const ResidualMember& m : residual_members) entry[std::string(m.key)] = (t.*m.values)[i];
    residuals.push_back(std::move(entry));
  }
  return residuals;
}

// Writes to `out` the text residuals_json(t).dump() gives. The keys and every number go
// through nlohmann's own serializer, so that each is written as dump() writes it: shortest
// round-trip digits, ".0" on integral values, null for NaN and infinity.
void write_residuals(const nlohmann::detail::output_adapter_t<char>& out, const TumbleFit& t) {
  nlohmann::detail::serializer<json> serializer(out, ' ');
  std::array<std::string, std::size(residual_members)> prefixes;  // {"angle_deg": ,"output_v":
  for (std::size_t k = 0; k < prefixes.size(); ++k)
    prefixes[k] = (k == 0 ? "{" : ",") + json(residual_members[k].key).dump() + ":";
  out->write_character('[');
  for (std::size_t i = 0; i < t.angle_deg.size(); ++i) {
    if (i > 0) out->write_character(',');
    for (std::size_t k = 0; k < prefixes.size(); ++k) {
      out->write_characters(prefixes[k].data(), prefixes[k].size());
      serializer.dump(json((t.*residual_members[k].values)[i]), false, false, 0);
    }
    out->write_character('}');
  }
  out->write_character(']');
}

// Counts what write_residuals would write, so that the text is allocated once at its size and
// holds no unused capacity for as long as it is kept.
class CountingOutput : public nlohmann::detail::output_adapter_protocol<char> {
 public:
  void write_character(char) override { ++size; }
  void write_characters(const char*, std::size_t length) override { size += length; }
  std::size_t size = 0;
};

// The tumble's members; its residuals (the only part that grows with the positions) as given.
json tumble_json(const TumbleFit& t, json residuals) {
  json harmonics_a = json::array(), harmonics_b = json::array();
  for (const auto& a : t.harmonic_a_v) harmonics_a.push_back(optional_json(a));
  for (const auto& b : t.harmonic_b_v) harmonics_b.push_back(optional_json(b));
  json j = {
      {"residual_rms_v", t.residual_rms_v},
      {"uncertainty", json::object()},
      {"pendulous_axis",
       t.pendulous_axis ? json(std::string(1, name_of(*t.pendulous_axis))) : json(nullptr)},
      {"pendulous_direction",
       t.pendulous_direction ? vector_json(*t.pendulous_direction) : json(nullptr)},
      {"harmonics_requested", t.harmonics_requested},
      {"harmonics_resolved", t.harmonics_resolved},
      {"degrees_of_freedom", t.degrees_of_freedom},
      {"harmonics_v", {{"a", harmonics_a}, {"b", harmonics_b}}},
      {"residuals", std::move(residuals)},
  };
  for (const TumbleParameter& p : tumble_parameters) {
    const std::string key(p.key);
    j[key] = optional_json(value_of(t, p.value));
    j["uncertainty"][key] = optional_json(value_of(t.uncertainty, p.uncertainty));
  }
  return j;
}

json dof_json(double dof) { return std::isinf(dof) ? json(nullptr) : json(dof); }

json budget_json(const ParameterBudget& b) {
  json contributions = json::array();
  for (const BudgetContribution& c : b.contributions) {
    json j{{"source", c.source},
           {"type", c.kind},
           {"distribution", std::string(name_of(c.distribution))},
           {"value", c.standard_uncertainty},
           {"unit", c.input_unit},
           {"sensitivity", c.sensitivity},
           {"contribution", c.contribution},
           {"dof", dof_json(c.dof)},
           {"counted", c.counted},
           {"in_type_a", c.in_type_a}};
    if (!c.note.empty()) j["note"] = c.note;
    contributions.push_back(j);
  }
  const RoundedResult r = round_gum(b.value, b.expanded_uncertainty);
  json j{{"value", b.value},
         {"unit", b.unit},
         {"contributions", contributions},
         {"combined", b.combined_standard_uncertainty},
         {"dof", dof_json(b.effective_dof)},
         {"dof_infinite", std::isinf(b.effective_dof)},
         {"k", b.coverage_factor},
         {"k_t", b.t_coverage_factor},
         {"k_basis", b.coverage_basis},
         {"U", b.expanded_uncertainty},
         {"coverage_probability", 0.95},
         {"rounded", {{"value", r.value}, {"U", r.uncertainty}}}};
  if (b.monte_carlo) {
    const MonteCarloSummary& m = *b.monte_carlo;
    j["monte_carlo"] = {{"trials", m.trials},
                        {"mean", m.mean},
                        {"u", m.standard_uncertainty},
                        {"low_95", m.low_95},
                        {"high_95", m.high_95},
                        {"tolerance", m.tolerance},
                        {"agrees_with_lpu", m.agrees_with_lpu}};
  }
  return j;
}

json tumble_budget_json(const TumbleBudget& t) {
  json j = json::object();
  for (const ParameterBudget& b : t.parameters) j[b.parameter] = budget_json(b);
  j[t.scale_factor_v_per_m_s2.parameter] = budget_json(t.scale_factor_v_per_m_s2);
  j["local_gravity_m_s2"] = t.local_gravity_m_s2;
  j["local_gravity_u_m_s2"] = t.local_gravity_u_m_s2;
  j["gravity_source"] = t.gravity_source;
  j["monte_carlo_disagrees"] = t.monte_carlo_disagrees;
  return j;
}

// Another model's budget: the same members as the tumble's, without the SI scale factor.
json model_budget_json(const ModelBudget& m) {
  json j = json::object();
  for (const ParameterBudget& b : m.parameters) j[b.parameter] = budget_json(b);
  j["local_gravity_m_s2"] = m.local_gravity_m_s2;
  j["local_gravity_u_m_s2"] = m.local_gravity_u_m_s2;
  j["gravity_source"] = m.gravity_source;
  j["monte_carlo_disagrees"] = m.monte_carlo_disagrees;
  return j;
}

json check_json(const ModelCheck& c) {
  json outliers = json::array();
  for (const Outlier& o : c.outliers)
    outliers.push_back({{"position", o.position},
                        {"line", o.line},
                        {"channel", o.channel},
                        {"angle_deg", optional_json(o.angle_deg)},
                        {"residual_v", o.residual_v},
                        {"sigma_v", o.sigma_v}});
  const LackOfFit& l = c.lack_of_fit;
  return {{"lack_of_fit",
           {{"basis", l.basis},
            {"statistic", l.statistic},
            {"dof", l.dof},
            {"reference_dof", dof_json(l.reference_dof)},
            {"p_value", optional_json(l.p_value)},
            {"significance", lack_of_fit_significance},
            {"rejected", l.rejected}}},
          {"outliers", outliers}};
}

json matrix_json(const MatrixFit& m, const std::optional<ModelCheck>& check) {
  json j{{"positions", m.positions},
         {"offset_v", vector_json(m.offset_v)},
         {"sensitivity_v_per_g", matrix_json(m.sensitivity_v_per_g)},
         {"residual_rms_g", m.residual_rms_g},
         {"residual_rms_v", vector_json(m.residual_rms_v)},
         {"degrees_of_freedom", m.degrees_of_freedom},
         {"uncertainty",
          {{"offset_v", vector_json(m.offset_uncertainty_v)},
           {"sensitivity_v_per_g", matrix_json(m.sensitivity_uncertainty_v_per_g)}}}};
  if (m.extended) {
    json terms = json::array();
    for (int c = 0; c < 3; ++c)
      for (const SecondOrderTerm& t : m.second_order[std::size_t(c)])
        terms.push_back({{"channel", std::string("u_") + "xyz"[c]},
                         {"term", second_order_term_name(t)},
                         {"first", t.first},
                         {"second", t.second},
                         {"coefficient_v_per_g2", t.coefficient_v},
                         {"uncertainty_v_per_g2", t.uncertainty_v}});
    j["second_order"] = terms;
    json k2 = json::array(), uk2 = json::array();
    for (int c = 0; c < 3; ++c) {
      k2.push_back(optional_json(m.k2_g_per_g2[std::size_t(c)]));
      uk2.push_back(optional_json(m.k2_uncertainty_g_per_g2[std::size_t(c)]));
    }
    j["k2_g_per_g2"] = k2;
    j["uncertainty"]["k2_g_per_g2"] = uk2;
  }
  if (check) j.update(check_json(*check));
  return j;
}

// The whole document; `residuals(axis, fit)` gives each tumble's "residuals" member.
template <class Residuals>
json calibration_tree(const CalibrationResult& result, const Residuals& residuals) {
  json doc{{"schema", calibration_schema}, {"axes", json::object()}};
  for (const auto& axis : result.axes) {
    if (!axis) continue;
    json a{{"positions", axis->positions}, {"readings", axis->readings}};
    if (axis->paper) {
      a["paper"] = {{"additive_v", axis->paper->additive_v},
                    {"multiplicative_v_per_g", axis->paper->multiplicative_v_per_g}};
      if (axis->paper_budget)
        a["paper"]["uncertainty_budget"] = model_budget_json(*axis->paper_budget);
    }
    if (axis->tumble) {
      a["tumble"] = tumble_json(*axis->tumble, residuals(axis->axis, *axis->tumble));
      if (axis->tumble_check) a["tumble"].update(check_json(*axis->tumble_check));
      if (axis->budget) a["tumble"]["uncertainty_budget"] = tumble_budget_json(*axis->budget);
    }
    doc["axes"][std::string(1, name_of(axis->axis))] = std::move(a);
  }
  if (result.matrix) doc["matrix"] = matrix_json(*result.matrix, result.matrix_check);
  if (result.matrix_budget)
    doc["matrix"]["uncertainty_budget"] = model_budget_json(*result.matrix_budget);
  if (result.matrix_extended)
    doc["matrix_extended"] = matrix_json(*result.matrix_extended, result.matrix_extended_check);
  if (result.matrix_extended_budget)
    doc["matrix_extended"]["uncertainty_budget"] =
        model_budget_json(*result.matrix_extended_budget);
  if (result.matrix)
    doc["three_axis_model"] = {{"trusted", result.trusted_three_axis_model.empty()
                                               ? json(nullptr)
                                               : json(result.trusted_three_axis_model)},
                               {"reason", result.trust_reason}};
  if (result.norm) {
    const NormFit& n = *result.norm;
    doc["norm"] = {{"positions", n.positions},
                   {"bias", vector_json(n.bias)},
                   {"scale_per_g", vector_json(n.scale_per_g)},
                   {"misalignment_rad",
                    {{"yz", n.misalignment_rad.yz},
                     {"zy", n.misalignment_rad.zy},
                     {"zx", n.misalignment_rad.zx}}},
                   {"residual_rms_g", n.residual_rms_g},
                   {"iterations", n.iterations}};
    if (result.norm_budget)
      doc["norm"]["uncertainty_budget"] = model_budget_json(*result.norm_budget);
  }
  if (!result.not_computed.empty()) {
    json skipped = json::array();
    for (const NotComputed& n : result.not_computed)
      skipped.push_back({{"method", n.what}, {"reason", n.reason}});
    doc["not_computed"] = skipped;
  }
  if (result.partial) {
    doc["partial"] = true;
    doc["positions_used"] = result.partial->positions_used;
    doc["positions_planned"] = result.partial->positions_planned;
  }
  return doc;
}

// Whether the tumble of `axis` in `doc` still has `placeholder` as its residuals (a top-level
// member given to to_json_text may have replaced "axes").
bool holds_placeholder(const json& doc, char axis, const std::string& placeholder) {
  const auto find = [](const json& j, const std::string& key) -> const json* {
    if (!j.is_object()) return nullptr;
    const auto it = j.find(key);
    return it == j.end() ? nullptr : &*it;
  };
  const json* j = find(doc, "axes");
  for (const std::string& key :
       {std::string(1, axis), std::string("tumble"), std::string("residuals")})
    if (j) j = find(*j, key);
  return j && j->is_string() && j->get_ref<const std::string&>() == placeholder;
}

}  // namespace

std::string second_order_term_name(const SecondOrderTerm& t) {
  static constexpr const char* f[] = {"f_x", "f_y", "f_z"};
  return t.first == t.second ? std::string(f[t.first]) + "^2"
                             : std::string(f[t.first]) + " " + f[t.second];
}

json to_json(const CalibrationResult& result) {
  return calibration_tree(result, [](Axis, const TumbleFit& t) { return residuals_json(t); });
}

json to_json_without_residuals(const CalibrationResult& result) {
  return calibration_tree(result, [](Axis, const TumbleFit&) { return json(); });
}

std::string to_json_text(const CalibrationResult& result, const json& top_level_members) {
  // Each tumble's residuals stand in the tree as a string that begins with a control
  // character, which no text of real data holds; dump() writes it as \u0001..., and the
  // residuals' text is written where that stands.
  std::array<std::string, 3> placeholders;
  json doc = calibration_tree(result, [&](Axis axis, const TumbleFit&) {
    std::string& p = placeholders[std::size_t(index_of(axis))];
    constexpr char mark = '\x01';
    p = std::string(1, mark) + "calbench residuals of " + name_of(axis) + mark;
    return json(p);
  });
  for (const auto& [key, value] : top_level_members.items()) doc[key] = value;

  struct Splice {
    std::size_t at;
    std::size_t length;
    const TumbleFit* fit;
  };
  std::vector<Splice> splices;
  std::string text;
  {
    std::vector<std::pair<std::string, const TumbleFit*>> present;
    for (const auto& axis : result.axes) {
      if (!axis || !axis->tumble) continue;
      const std::string& p = placeholders[std::size_t(index_of(axis->axis))];
      if (holds_placeholder(doc, name_of(axis->axis), p))
        present.emplace_back(json(p).dump(), &*axis->tumble);
    }
    text = doc.dump();
    doc = nullptr;
    for (const auto& [dumped, fit] : present) {
      const std::size_t at = text.find(dumped);
      if (at == std::string::npos || text.find(dumped, at + 1) != std::string::npos)
        throw std::logic_error("to_json_text: the residuals' placeholder is not in the text once");
      splices.push_back({at, dumped.size(), fit});
    }
  }
  std::sort(splices.begin(), splices.end(),
            [](const Splice& a, const Splice& b) { return a.at < b.at; });

  const auto counted = std::make_shared<CountingOutput>();
  std::size_t size = text.size();
  for (const Splice& s : splices) {
    counted->size = 0;
    write_residuals(counted, *s.fit);
    size += counted->size - s.length;
  }
  std::string out;
  out.reserve(size);
  const nlohmann::detail::output_adapter_t<char> output =
      nlohmann::detail::output_adapter<char>(out);
  std::size_t from = 0;
  for (const Splice& s : splices) {
    out.append(text, from, s.at - from);
    write_residuals(output, *s.fit);
    from = s.at + s.length;
  }
  out.append(text, from, std::string::npos);
  return out;
}

}  // namespace calbench::calibration
