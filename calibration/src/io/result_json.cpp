#include "calbench/calibration/result_json.hpp"

#include <nlohmann/json.hpp>

namespace calbench::calibration {
namespace {

using nlohmann::json;

json optional_json(const std::optional<double>& v) { return v ? json(*v) : json(nullptr); }

json vector_json(const Vector3& v) { return json::array({v[0], v[1], v[2]}); }
json matrix_json(const Matrix3& m) {
  return json::array({vector_json(m[0]), vector_json(m[1]), vector_json(m[2])});
}

json tumble_json(const TumbleFit& t) {
  json harmonics_a = json::array(), harmonics_b = json::array();
  for (const auto& a : t.harmonic_a_v) harmonics_a.push_back(optional_json(a));
  for (const auto& b : t.harmonic_b_v) harmonics_b.push_back(optional_json(b));
  json residuals = json::array();
  for (std::size_t i = 0; i < t.angle_deg.size(); ++i)
    residuals.push_back({{"angle_deg", t.angle_deg[i]},
                         {"output_v", t.output_v[i]},
                         {"residual_v", t.residual_v[i]}});
  return {
      {"scale_factor_v_per_g", t.scale_factor_v_per_g},
      {"bias_g", t.bias_g},
      {"bias_v", t.bias_v},
      {"k2_g_per_g2", optional_json(t.k2_g_per_g2)},
      {"k3_g_per_g3", optional_json(t.k3_g_per_g3)},
      {"misalignment_p_rad", optional_json(t.misalignment_p_rad)},
      {"misalignment_o_rad", optional_json(t.misalignment_o_rad)},
      {"cross_coupling_ip_g_per_g2", optional_json(t.cross_coupling_ip_g_per_g2)},
      {"residual_rms_v", t.residual_rms_v},
      {"uncertainty",
       {{"scale_factor_v_per_g", t.uncertainty.scale_factor_v_per_g},
        {"bias_g", t.uncertainty.bias_g},
        {"bias_v", t.uncertainty.bias_v},
        {"k2_g_per_g2", optional_json(t.uncertainty.k2_g_per_g2)},
        {"k3_g_per_g3", optional_json(t.uncertainty.k3_g_per_g3)},
        {"misalignment_p_rad", optional_json(t.uncertainty.misalignment_p_rad)},
        {"misalignment_o_rad", optional_json(t.uncertainty.misalignment_o_rad)},
        {"cross_coupling_ip_g_per_g2", optional_json(t.uncertainty.cross_coupling_ip_g_per_g2)}}},
      {"pendulous_axis",
       t.pendulous_axis ? json(std::string(1, name_of(*t.pendulous_axis))) : json(nullptr)},
      {"pendulous_direction",
       t.pendulous_direction ? vector_json(*t.pendulous_direction) : json(nullptr)},
      {"harmonics_requested", t.harmonics_requested},
      {"harmonics_resolved", t.harmonics_resolved},
      {"degrees_of_freedom", t.degrees_of_freedom},
      {"harmonics_v", {{"a", harmonics_a}, {"b", harmonics_b}}},
      {"residuals", residuals},
  };
}

const json& required(const json& object, const std::string& key, const std::string& path) {
  if (!object.is_object() || !object.contains(key))
    throw std::runtime_error("calibration JSON: missing " + path + "/" + key);
  return object.at(key);
}

double number(const json& object, const std::string& key, const std::string& path) {
  const json& v = required(object, key, path);
  if (!v.is_number())
    throw std::runtime_error("calibration JSON: " + path + "/" + key + " is not a number");
  return v.get<double>();
}

std::optional<double> optional_number(const json& object, const std::string& key) {
  if (!object.contains(key) || object.at(key).is_null()) return std::nullopt;
  return object.at(key).get<double>();
}

Vector3 vector_from(const json& v, const std::string& path) {
  if (!v.is_array() || v.size() != 3)
    throw std::runtime_error("calibration JSON: " + path + " is not 3 numbers");
  return {v[0].get<double>(), v[1].get<double>(), v[2].get<double>()};
}

}  // namespace

json to_json(const CalibrationResult& result) {
  json doc{{"schema", calibration_schema}, {"axes", json::object()}};
  for (const auto& axis : result.axes) {
    if (!axis) continue;
    json a{{"positions", axis->positions}, {"readings", axis->readings}};
    if (axis->paper)
      a["paper"] = {{"additive_v", axis->paper->additive_v},
                    {"multiplicative_v_per_g", axis->paper->multiplicative_v_per_g}};
    if (axis->tumble) a["tumble"] = tumble_json(*axis->tumble);
    doc["axes"][std::string(1, name_of(axis->axis))] = a;
  }
  if (result.matrix) {
    const MatrixFit& m = *result.matrix;
    doc["matrix"] = {{"positions", m.positions},
                     {"offset_v", vector_json(m.offset_v)},
                     {"sensitivity_v_per_g", matrix_json(m.sensitivity_v_per_g)},
                     {"residual_rms_g", m.residual_rms_g},
                     {"residual_rms_v", vector_json(m.residual_rms_v)},
                     {"degrees_of_freedom", m.degrees_of_freedom},
                     {"uncertainty",
                      {{"offset_v", vector_json(m.offset_uncertainty_v)},
                       {"sensitivity_v_per_g", matrix_json(m.sensitivity_uncertainty_v_per_g)}}}};
  }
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
  }
  if (!result.not_computed.empty()) {
    json skipped = json::array();
    for (const NotComputed& n : result.not_computed)
      skipped.push_back({{"method", n.what}, {"reason", n.reason}});
    doc["not_computed"] = skipped;
  }
  return doc;
}

CalibrationResult calibration_from_json(const json& doc) {
  if (!doc.is_object() || doc.value("schema", "") != calibration_schema)
    throw std::runtime_error(std::string("calibration JSON: /schema is not \"") +
                             calibration_schema + "\"");
  CalibrationResult result;
  if (doc.contains("axes")) {
    for (const auto& [name, a] : doc.at("axes").items()) {
      const auto axis = axis_from_name(name);
      if (!axis) throw std::runtime_error("calibration JSON: /axes/" + name + " is not X, Y or Z");
      const std::string path = "/axes/" + name;
      AxisCalibration c{*axis, a.value("positions", std::size_t{0}),
                        a.value("readings", std::size_t{0}), std::nullopt, std::nullopt};
      if (a.contains("paper")) {
        const json& p = a.at("paper");
        c.paper = PaperConstants{number(p, "additive_v", path + "/paper"),
                                 number(p, "multiplicative_v_per_g", path + "/paper")};
      }
      if (a.contains("tumble")) {
        const json& t = a.at("tumble");
        TumbleFit fit;
        fit.axis = *axis;
        fit.scale_factor_v_per_g = number(t, "scale_factor_v_per_g", path + "/tumble");
        fit.bias_g = number(t, "bias_g", path + "/tumble");
        fit.bias_v = number(t, "bias_v", path + "/tumble");
        fit.k2_g_per_g2 = optional_number(t, "k2_g_per_g2");
        fit.k3_g_per_g3 = optional_number(t, "k3_g_per_g3");
        fit.misalignment_p_rad = optional_number(t, "misalignment_p_rad");
        fit.misalignment_o_rad = optional_number(t, "misalignment_o_rad");
        fit.cross_coupling_ip_g_per_g2 = optional_number(t, "cross_coupling_ip_g_per_g2");
        fit.residual_rms_v = t.value("residual_rms_v", 0.0);
        fit.harmonics_requested = t.value("harmonics_requested", 0);
        fit.harmonics_resolved = t.value("harmonics_resolved", 0);
        fit.degrees_of_freedom = t.value("degrees_of_freedom", std::size_t{0});
        if (t.contains("pendulous_direction") && t.at("pendulous_direction").is_array())
          fit.pendulous_direction =
              vector_from(t.at("pendulous_direction"), path + "/tumble/pendulous_direction");
        if (t.contains("pendulous_axis") && t.at("pendulous_axis").is_string())
          fit.pendulous_axis = axis_from_name(t.at("pendulous_axis").get<std::string>());
        if (t.contains("uncertainty")) {
          const json& u = t.at("uncertainty");
          fit.uncertainty.scale_factor_v_per_g = u.value("scale_factor_v_per_g", 0.0);
          fit.uncertainty.bias_g = u.value("bias_g", 0.0);
          fit.uncertainty.bias_v = u.value("bias_v", 0.0);
          fit.uncertainty.k2_g_per_g2 = optional_number(u, "k2_g_per_g2");
          fit.uncertainty.k3_g_per_g3 = optional_number(u, "k3_g_per_g3");
          fit.uncertainty.misalignment_p_rad = optional_number(u, "misalignment_p_rad");
          fit.uncertainty.misalignment_o_rad = optional_number(u, "misalignment_o_rad");
          fit.uncertainty.cross_coupling_ip_g_per_g2 =
              optional_number(u, "cross_coupling_ip_g_per_g2");
        }
        c.tumble = fit;
      }
      result.axes[std::size_t(index_of(*axis))] = c;
    }
  }
  if (doc.contains("matrix")) {
    const json& m = doc.at("matrix");
    MatrixFit fit;
    fit.offset_v = vector_from(required(m, "offset_v", "/matrix"), "/matrix/offset_v");
    const json& s = required(m, "sensitivity_v_per_g", "/matrix");
    if (!s.is_array() || s.size() != 3)
      throw std::runtime_error("calibration JSON: /matrix/sensitivity_v_per_g is not a 3x3 matrix");
    for (int r = 0; r < 3; ++r)
      fit.sensitivity_v_per_g[r] =
          vector_from(s[r], "/matrix/sensitivity_v_per_g/" + std::to_string(r));
    fit.residual_rms_g = m.value("residual_rms_g", 0.0);
    fit.positions = m.value("positions", std::size_t{0});
    if (m.contains("uncertainty")) {
      const json& u = m.at("uncertainty");
      if (u.contains("offset_v"))
        fit.offset_uncertainty_v = vector_from(u.at("offset_v"), "/matrix/uncertainty/offset_v");
      if (u.contains("sensitivity_v_per_g"))
        for (int r = 0; r < 3; ++r)
          fit.sensitivity_uncertainty_v_per_g[r] = vector_from(
              u.at("sensitivity_v_per_g")[r], "/matrix/uncertainty/sensitivity_v_per_g");
    }
    result.matrix = fit;
  }
  if (doc.contains("norm")) {
    const json& n = doc.at("norm");
    NormFit fit;
    fit.bias = vector_from(required(n, "bias", "/norm"), "/norm/bias");
    fit.scale_per_g = vector_from(required(n, "scale_per_g", "/norm"), "/norm/scale_per_g");
    const json& mis = required(n, "misalignment_rad", "/norm");
    fit.misalignment_rad = {number(mis, "yz", "/norm/misalignment_rad"),
                            number(mis, "zy", "/norm/misalignment_rad"),
                            number(mis, "zx", "/norm/misalignment_rad")};
    fit.residual_rms_g = n.value("residual_rms_g", 0.0);
    fit.iterations = n.value("iterations", 0);
    fit.positions = n.value("positions", std::size_t{0});
    result.norm = fit;
  }
  return result;
}

}  // namespace calbench::calibration
