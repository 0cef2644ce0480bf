// calibration_from_json: the calibration JSON back into a CalibrationResult, every member that
// to_json writes, each checked for its type with the JSON pointer named in the error.
#include <algorithm>
#include <array>
#include <cstdint>
#include <limits>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <utility>
#include <vector>

#include "calbench/calibration/result_json.hpp"
#include "calbench/jsonio/pointer.hpp"

namespace calbench::calibration {

CalibrationJsonError::CalibrationJsonError(std::string pointer, const std::string& problem)
    : std::runtime_error("calibration JSON: " + (pointer.empty() ? std::string() : pointer + " ") +
                         problem),
      pointer_(std::move(pointer)) {}

namespace {

using nlohmann::json;

constexpr double not_a_number = std::numeric_limits<double>::quiet_NaN();

// The pointer of `key` below a value (RFC 6901's escapes: jsonio::pointer_of).
std::string pointer_token(std::string_view key) {
  return jsonio::pointer_of({std::string(key)}).substr(1);
}

// A value of the document with its JSON pointer: each read checks the type and names the
// pointer when it is not what the schema says.
class Node {
 public:
  Node(const json& value, std::string pointer) : value_(&value), pointer_(std::move(pointer)) {}

  const json& value() const { return *value_; }
  const std::string& pointer() const { return pointer_; }
  [[noreturn]] void fail(const std::string& problem) const {
    throw CalibrationJsonError(pointer_, problem);
  }

  // The member `key`, which must be there (and this an object).
  Node at(std::string_view key) const {
    if (const auto member = find(key)) return *member;
    throw CalibrationJsonError(pointer_ + "/" + pointer_token(key), "is missing");
  }
  // The member `key`, or nullopt when it is absent; this must be an object.
  std::optional<Node> find(std::string_view key) const {
    if (!value_->is_object()) fail("is not an object");
    const auto it = value_->find(key);
    if (it == value_->end()) return std::nullopt;
    return Node(*it, pointer_ + "/" + pointer_token(key));
  }
  // The elements of an array.
  std::vector<Node> elements() const {
    if (!value_->is_array()) fail("is not an array");
    std::vector<Node> out;
    out.reserve(value_->size());
    for (std::size_t i = 0; i < value_->size(); ++i)
      out.emplace_back((*value_)[i], pointer_ + "/" + std::to_string(i));
    return out;
  }
  // The members of an object, in the document's order.
  std::vector<std::pair<std::string, Node>> members() const {
    if (!value_->is_object()) fail("is not an object");
    std::vector<std::pair<std::string, Node>> out;
    for (const auto& [key, v] : value_->items())
      out.emplace_back(key, Node(v, pointer_ + "/" + pointer_token(key)));
    return out;
  }

  double number() const {
    if (!value_->is_number()) fail("is not a number");
    return value_->get<double>();
  }
  // A number that to_json writes as null where it is NaN or infinite (JSON has neither).
  double real() const { return value_->is_null() ? not_a_number : number(); }
  std::optional<double> optional_number() const {
    if (value_->is_null()) return std::nullopt;
    return number();
  }
  // A dof: null stands for infinity.
  double dof() const { return value_->is_null() ? infinite_dof : number(); }
  std::size_t count() const {
    if (!value_->is_number_unsigned()) fail("is not a count (an integer of 0 or more)");
    return value_->get<std::size_t>();
  }
  int integer() const {
    if (!value_->is_number_integer() ||
        value_->get<std::int64_t>() < std::numeric_limits<int>::min() ||
        value_->get<std::int64_t>() > std::numeric_limits<int>::max())
      fail("is not an integer");
    return value_->get<int>();
  }
  bool boolean() const {
    if (!value_->is_boolean()) fail("is not true or false");
    return value_->get<bool>();
  }
  std::string text() const {
    if (!value_->is_string()) fail("is not a string");
    return value_->get<std::string>();
  }
  Vector3 vector3(double (Node::*element)() const = &Node::number) const {
    const std::vector<Node> e = elements();
    if (e.size() != 3) fail("is not 3 numbers");
    return {(e[0].*element)(), (e[1].*element)(), (e[2].*element)()};
  }
  Matrix3 matrix3(double (Node::*element)() const = &Node::number) const {
    const std::vector<Node> rows = elements();
    if (rows.size() != 3) fail("is not a 3x3 matrix");
    return {rows[0].vector3(element), rows[1].vector3(element), rows[2].vector3(element)};
  }

 private:
  const json* value_;
  std::string pointer_;
};

// The member `key` read by `read`, or `fallback` when it is absent (a document of an older
// writer).
template <class T, class Read>
T member_or(const Node& object, std::string_view key, T fallback, Read read) {
  const std::optional<Node> m = object.find(key);
  return m ? read(*m) : fallback;
}
double real_or(const Node& o, std::string_view key, double fallback) {
  return member_or(o, key, fallback, [](const Node& n) { return n.real(); });
}
std::optional<double> optional_number_of(const Node& o, std::string_view key) {
  return member_or(o, key, std::optional<double>(),
                   [](const Node& n) { return n.optional_number(); });
}
std::size_t count_or(const Node& o, std::string_view key, std::size_t fallback = 0) {
  return member_or(o, key, fallback, [](const Node& n) { return n.count(); });
}
int integer_or(const Node& o, std::string_view key, int fallback = 0) {
  return member_or(o, key, fallback, [](const Node& n) { return n.integer(); });
}
bool boolean_or(const Node& o, std::string_view key, bool fallback) {
  return member_or(o, key, fallback, [](const Node& n) { return n.boolean(); });
}
std::string text_or(const Node& o, std::string_view key, std::string fallback = "") {
  return member_or(o, key, std::move(fallback), [](const Node& n) { return n.text(); });
}
double dof_or(const Node& o, std::string_view key) {
  return member_or(o, key, infinite_dof, [](const Node& n) { return n.dof(); });
}
std::optional<Axis> axis_of(const Node& n) {
  const std::string name = n.text();
  const std::optional<Axis> axis = name.size() == 1 ? axis_from_name(name) : std::nullopt;
  if (!axis) n.fail("is not X, Y or Z");
  return axis;
}

Distribution distribution_of(const Node& n) {
  const std::string name = n.text();
  for (const Distribution d : {Distribution::normal, Distribution::rectangular,
                               Distribution::triangular, Distribution::student_t})
    if (name == name_of(d)) return d;
  n.fail("is not a distribution (normal, rectangular, triangular, student_t)");
}

BudgetContribution contribution_from(const Node& c) {
  BudgetContribution b;
  b.source = text_or(c, "source");
  b.kind = text_or(c, "type");
  if (const auto d = c.find("distribution")) b.distribution = distribution_of(*d);
  b.standard_uncertainty = real_or(c, "value", 0.0);
  b.input_unit = text_or(c, "unit");
  b.sensitivity = real_or(c, "sensitivity", 0.0);
  b.contribution = real_or(c, "contribution", 0.0);
  b.dof = dof_or(c, "dof");
  b.counted = boolean_or(c, "counted", true);
  b.note = text_or(c, "note");
  b.in_type_a = boolean_or(c, "in_type_a", false);
  return b;
}

// One parameter's budget; "rounded" and "coverage_probability" follow from the rest.
ParameterBudget budget_from(const std::string& key, const Node& j) {
  ParameterBudget b;
  b.parameter = key;
  b.value = real_or(j, "value", 0.0);
  b.unit = text_or(j, "unit");
  b.combined_standard_uncertainty = real_or(j, "combined", 0.0);
  b.effective_dof = dof_or(j, "dof");
  b.coverage_factor = real_or(j, "k", 2.0);
  b.t_coverage_factor = real_or(j, "k_t", b.coverage_factor);
  b.coverage_basis = text_or(j, "k_basis");
  b.expanded_uncertainty = real_or(j, "U", 0.0);
  if (const auto contributions = j.find("contributions"))
    for (const Node& c : contributions->elements()) b.contributions.push_back(contribution_from(c));
  if (const auto mc = j.find("monte_carlo")) {
    b.monte_carlo = MonteCarloSummary{count_or(*mc, "trials"),
                                      real_or(*mc, "mean", 0.0),
                                      real_or(*mc, "u", 0.0),
                                      real_or(*mc, "low_95", 0.0),
                                      real_or(*mc, "high_95", 0.0),
                                      real_or(*mc, "tolerance", 0.0),
                                      boolean_or(*mc, "agrees_with_lpu", false)};
  }
  return b;
}

// The parameters in the order tumble_budget computes them (its JSON holds them by name).
constexpr std::string_view budget_order[] = {"scale_factor_v_per_g", "bias_v", "bias_g",
                                             "k2_g_per_g2", "misalignment_p_rad"};

TumbleBudget tumble_budget_from(Axis axis, const Node& j) {
  TumbleBudget t;
  t.axis = axis;
  for (const auto& [key, v] : j.members()) {
    if (!v.value().is_object()) continue;
    if (key == "scale_factor_v_per_m_s2")
      t.scale_factor_v_per_m_s2 = budget_from(key, v);
    else
      t.parameters.push_back(budget_from(key, v));
  }
  const auto rank = [](const ParameterBudget& b) {
    return std::ranges::find(budget_order, b.parameter) - std::begin(budget_order);
  };
  std::ranges::stable_sort(t.parameters, {}, rank);
  t.local_gravity_m_s2 = real_or(j, "local_gravity_m_s2", standard_gravity_m_s2);
  t.local_gravity_u_m_s2 = real_or(j, "local_gravity_u_m_s2", 0.0);
  t.gravity_source = text_or(j, "gravity_source");
  t.monte_carlo_disagrees = boolean_or(j, "monte_carlo_disagrees", false);
  return t;
}

ModelBudget model_budget_from(const Node& j) {
  ModelBudget m;
  for (const auto& [key, v] : j.members())
    if (v.value().is_object()) m.parameters.push_back(budget_from(key, v));
  m.local_gravity_m_s2 = real_or(j, "local_gravity_m_s2", standard_gravity_m_s2);
  m.local_gravity_u_m_s2 = real_or(j, "local_gravity_u_m_s2", 0.0);
  m.gravity_source = text_or(j, "gravity_source");
  m.monte_carlo_disagrees = boolean_or(j, "monte_carlo_disagrees", false);
  return m;
}

// The lack of fit and outliers of a model's section ("significance" is the constant).
std::optional<ModelCheck> check_from(const Node& section) {
  const std::optional<Node> l = section.find("lack_of_fit");
  if (!l) return std::nullopt;
  ModelCheck c;
  c.lack_of_fit.basis = text_or(*l, "basis");
  c.lack_of_fit.statistic = real_or(*l, "statistic", 0.0);
  c.lack_of_fit.dof = real_or(*l, "dof", 0.0);
  c.lack_of_fit.reference_dof = dof_or(*l, "reference_dof");
  c.lack_of_fit.p_value = optional_number_of(*l, "p_value");
  c.lack_of_fit.rejected = boolean_or(*l, "rejected", false);
  if (const auto outliers = section.find("outliers"))
    for (const Node& o : outliers->elements())
      c.outliers.push_back({count_or(o, "position"), count_or(o, "line"), text_or(o, "channel"),
                            optional_number_of(o, "angle_deg"), real_or(o, "residual_v", 0.0),
                            real_or(o, "sigma_v", 0.0)});
  return c;
}

std::vector<std::optional<double>> optional_numbers(const Node& array) {
  std::vector<std::optional<double>> out;
  for (const Node& e : array.elements()) out.push_back(e.optional_number());
  return out;
}

// One entry of a tumble's "residuals" into the fit's per-position series.
void add_residual(TumbleFit& fit, const Node& entry) {
  fit.angle_deg.push_back(entry.at("angle_deg").real());
  fit.output_v.push_back(entry.at("output_v").real());
  fit.residual_v.push_back(entry.at("residual_v").real());
}

// A tumble parameter's member read from `o`: a double one (always determined) by
// `read_double`, an optional one as a number, or nullopt when null or absent.
template <class Of, class ReadDouble>
void read_parameter(Of& into, const TumbleMember<Of>& member, const Node& o, std::string_view key,
                    ReadDouble read_double) {
  if (const auto* always = std::get_if<double Of::*>(&member))
    into.** always = read_double(o, key);
  else
    into.*std::get<std::optional<double> Of::*>(member) = optional_number_of(o, key);
}

// A document of an older writer may lack any of the standard uncertainties.
TumbleUncertainty tumble_uncertainty_from(const Node& u) {
  TumbleUncertainty t;
  for (const TumbleParameter& p : tumble_parameters)
    read_parameter(t, p.uncertainty, u, p.key,
                   [](const Node& o, std::string_view key) { return real_or(o, key, 0.0); });
  return t;
}

TumbleFit tumble_from(Axis axis, const Node& t) {
  TumbleFit fit;
  fit.axis = axis;
  for (const TumbleParameter& p : tumble_parameters)
    read_parameter(fit, p.value, t, p.key,
                   [](const Node& o, std::string_view key) { return o.at(key).number(); });
  fit.residual_rms_v = real_or(t, "residual_rms_v", 0.0);
  fit.harmonics_requested = integer_or(t, "harmonics_requested");
  fit.harmonics_resolved = integer_or(t, "harmonics_resolved");
  fit.degrees_of_freedom = count_or(t, "degrees_of_freedom");
  if (const auto d = t.find("pendulous_direction"); d && !d->value().is_null())
    fit.pendulous_direction = d->vector3(&Node::real);
  if (const auto a = t.find("pendulous_axis"); a && !a->value().is_null())
    fit.pendulous_axis = axis_of(*a);
  if (const auto u = t.find("uncertainty")) fit.uncertainty = tumble_uncertainty_from(*u);
  if (const auto h = t.find("harmonics_v")) {
    if (const auto a = h->find("a")) fit.harmonic_a_v = optional_numbers(*a);
    if (const auto b = h->find("b")) fit.harmonic_b_v = optional_numbers(*b);
  }
  if (const auto residuals = t.find("residuals"))
    for (const Node& entry : residuals->elements()) add_residual(fit, entry);
  fit.positions = fit.angle_deg.size();
  return fit;
}

AxisCalibration axis_from(Axis axis, const Node& a) {
  AxisCalibration c;
  c.axis = axis;
  c.positions = count_or(a, "positions");
  c.readings = count_or(a, "readings");
  if (const auto p = a.find("paper")) {
    c.paper =
        PaperConstants{p->at("additive_v").number(), p->at("multiplicative_v_per_g").number()};
    if (const auto b = p->find("uncertainty_budget")) c.paper_budget = model_budget_from(*b);
  }
  if (const auto t = a.find("tumble")) {
    c.tumble = tumble_from(axis, *t);
    c.tumble_check = check_from(*t);
    if (const auto b = t->find("uncertainty_budget")) c.budget = tumble_budget_from(axis, *b);
  }
  return c;
}

// A term of the extended model; its "term" text follows from first and second.
SecondOrderTerm second_order_term_from(const Node& t, int& channel) {
  const Node channel_node = t.at("channel");
  const std::string name = channel_node.text();
  const std::optional<Axis> axis =
      name.size() == 3 && name.starts_with("u_") ? axis_from_name(name.substr(2)) : std::nullopt;
  if (!axis) channel_node.fail("is not u_x, u_y or u_z");
  channel = index_of(*axis);
  const auto factor = [&](const char* key) {
    const Node n = t.at(key);
    const int f = n.integer();
    if (f < 0 || f > 2) n.fail("is not 0, 1 or 2");
    return f;
  };
  return {factor("first"), factor("second"), real_or(t, "coefficient_v_per_g2", 0.0),
          real_or(t, "uncertainty_v_per_g2", 0.0)};
}

std::array<std::optional<double>, 3> three_optional_numbers(const Node& array) {
  const std::vector<Node> e = array.elements();
  if (e.size() != 3) array.fail("is not 3 numbers or nulls");
  return {e[0].optional_number(), e[1].optional_number(), e[2].optional_number()};
}

MatrixFit matrix_from(const Node& m) {
  MatrixFit fit;
  fit.offset_v = m.at("offset_v").vector3();
  fit.sensitivity_v_per_g = m.at("sensitivity_v_per_g").matrix3();
  fit.residual_rms_g = real_or(m, "residual_rms_g", 0.0);
  fit.positions = count_or(m, "positions");
  fit.degrees_of_freedom = count_or(m, "degrees_of_freedom");
  if (const auto r = m.find("residual_rms_v")) fit.residual_rms_v = r->vector3(&Node::real);
  if (const auto u = m.find("uncertainty")) {
    if (const auto o = u->find("offset_v")) fit.offset_uncertainty_v = o->vector3(&Node::real);
    if (const auto s = u->find("sensitivity_v_per_g"))
      fit.sensitivity_uncertainty_v_per_g = s->matrix3(&Node::real);
    if (const auto k2 = u->find("k2_g_per_g2"))
      fit.k2_uncertainty_g_per_g2 = three_optional_numbers(*k2);
  }
  if (const auto terms = m.find("second_order")) {
    fit.extended = true;
    for (const Node& t : terms->elements()) {
      int channel = 0;
      const SecondOrderTerm term = second_order_term_from(t, channel);
      fit.second_order[std::size_t(channel)].push_back(term);
    }
  }
  if (const auto k2 = m.find("k2_g_per_g2")) fit.k2_g_per_g2 = three_optional_numbers(*k2);
  return fit;
}

NormFit norm_from(const Node& n) {
  NormFit fit;
  fit.bias = n.at("bias").vector3();
  fit.scale_per_g = n.at("scale_per_g").vector3();
  const Node mis = n.at("misalignment_rad");
  fit.misalignment_rad = {mis.at("yz").number(), mis.at("zy").number(), mis.at("zx").number()};
  fit.residual_rms_g = real_or(n, "residual_rms_g", 0.0);
  fit.iterations = integer_or(n, "iterations");
  fit.positions = count_or(n, "positions");
  return fit;
}

void read_three_axis(const Node& doc, CalibrationResult& result) {
  if (const auto m = doc.find("matrix")) {
    result.matrix = matrix_from(*m);
    result.matrix_check = check_from(*m);
    if (const auto b = m->find("uncertainty_budget")) result.matrix_budget = model_budget_from(*b);
  }
  if (const auto m = doc.find("matrix_extended")) {
    result.matrix_extended = matrix_from(*m);
    result.matrix_extended_check = check_from(*m);
    if (const auto b = m->find("uncertainty_budget"))
      result.matrix_extended_budget = model_budget_from(*b);
  }
  if (const auto t = doc.find("three_axis_model")) {
    if (const auto trusted = t->find("trusted"); trusted && !trusted->value().is_null())
      result.trusted_three_axis_model = trusted->text();
    result.trust_reason = text_or(*t, "reason");
  }
}

void read_marks(const Node& doc, CalibrationResult& result) {
  if (const auto skipped = doc.find("not_computed"))
    for (const Node& n : skipped->elements())
      result.not_computed.push_back({n.at("method").text(), n.at("reason").text()});
  if (const auto partial = doc.find("partial"); partial && partial->boolean())
    result.partial =
        PartialRun{doc.at("positions_used").count(), doc.at("positions_planned").count()};
}

CalibrationResult result_from(const Node& doc) {
  if (!doc.value().is_object()) doc.fail("is not an object");
  const std::optional<Node> schema = doc.find("schema");
  if (!schema || !schema->value().is_string() || schema->value() != calibration_schema)
    throw CalibrationJsonError("/schema", std::string("is not \"") + calibration_schema + "\"");
  CalibrationResult result;
  if (const auto axes = doc.find("axes"))
    for (const auto& [name, a] : axes->members()) {
      const std::optional<Axis> axis = name.size() == 1 ? axis_from_name(name) : std::nullopt;
      if (!axis) a.fail("is not an axis: X, Y or Z");
      result.axes[std::size_t(index_of(*axis))] = axis_from(*axis, a);
    }
  read_three_axis(doc, result);
  if (const auto n = doc.find("norm")) {
    result.norm = norm_from(*n);
    if (const auto b = n->find("uncertainty_budget")) result.norm_budget = model_budget_from(*b);
  }
  read_marks(doc, result);
  return result;
}

// Parse events at these depths (nlohmann's: the document is 0) are a tumble's residual entries:
// /axes/A/tumble/residuals/N.
constexpr int residual_entry_depth = 5;
constexpr int max_depth = 64;

}  // namespace

CalibrationResult calibration_from_json(const json& document) {
  return result_from(Node(document, ""));
}

CalibrationResult calibration_from_json_text(std::string_view text) {
  // The residual entries are read as each is parsed and left out of the tree.
  std::array<std::string, residual_entry_depth> keys;
  std::array<TumbleFit, 3> series;  // the per-position series by axis
  const json::parser_callback_t read_entry = [&](int depth, json::parse_event_t event,
                                                 json& parsed) {
    if (depth > max_depth)
      throw CalibrationJsonError("", "nests deeper than " + std::to_string(max_depth) + " levels");
    if (event == json::parse_event_t::key && depth < residual_entry_depth)
      keys[std::size_t(depth)] = parsed.get<std::string>();
    if (event != json::parse_event_t::object_end || depth != residual_entry_depth ||
        keys[1] != "axes" || keys[3] != "tumble" || keys[4] != "residuals")
      return true;
    const std::optional<Axis> axis = keys[2].size() == 1 ? axis_from_name(keys[2]) : std::nullopt;
    if (!axis) return true;  // an axis that is not one is refused with the rest of the tree
    TumbleFit& fit = series[std::size_t(index_of(*axis))];
    add_residual(fit, Node(parsed, "/axes/" + pointer_token(keys[2]) + "/tumble/residuals/" +
                                       std::to_string(fit.angle_deg.size())));
    return false;
  };
  json tree;
  try {
    tree = json::parse(text.begin(), text.end(), read_entry);
  } catch (const json::parse_error& e) {
    throw CalibrationJsonError("", std::string("is not JSON: ") + e.what());
  }
  CalibrationResult result = result_from(Node(tree, ""));
  for (auto& axis : result.axes) {
    if (!axis || !axis->tumble) continue;
    TumbleFit& from_text = series[std::size_t(index_of(axis->axis))];
    axis->tumble->angle_deg = std::move(from_text.angle_deg);
    axis->tumble->output_v = std::move(from_text.output_v);
    axis->tumble->residual_v = std::move(from_text.residual_v);
    axis->tumble->positions = axis->tumble->angle_deg.size();
  }
  return result;
}

}  // namespace calbench::calibration
