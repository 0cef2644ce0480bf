#include "stored_run.hpp"

#include <openssl/evp.h>
#include <unistd.h>

#include <array>
#include <set>

#include "calbench/base/files.hpp"
#include "calbench/instruments/bench_config.hpp"
#include "calbench/jsonio/parse.hpp"
#include "calbench/records/conditions.hpp"
#include "calbench/records/run_info.hpp"

namespace calbench::daemon {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

constexpr std::array<const char*, 3> axis_names{"X", "Y", "Z"};

// Keys of a model's object that hold no calibrated value: counts, fit diagnostics, the
// residuals, and the uncertainties (read beside each value).
const std::set<std::string>& not_values() {
  static const std::set<std::string> keys{"positions",
                                          "readings",
                                          "degrees_of_freedom",
                                          "iterations",
                                          "harmonics_v",
                                          "harmonics_requested",
                                          "harmonics_resolved",
                                          "lack_of_fit",
                                          "outliers",
                                          "residuals",
                                          "pendulous_axis",
                                          "pendulous_direction",
                                          "uncertainty",
                                          "uncertainty_budget",
                                          "monte_carlo",
                                          "second_order",
                                          "partial",
                                          "reason",
                                          "trusted"};
  return keys;
}

// The store's name of a calibration.json model key.
std::string model_name(const std::string& key) {
  return key == "matrix_extended" ? "extended_matrix" : key;
}

// The element of an uncertainty or budget node that goes with element `index` of a value (an
// array's element, or an object's member named by the axis); null when there is none.
const json& element_of(const json& node, std::size_t index) {
  static const json none;
  if (node.is_array() && index < node.size()) return node[index];
  if (node.is_object() && index < axis_names.size()) {
    const auto it = node.find(axis_names[index]);
    if (it != node.end()) return *it;
  }
  return none;
}

const json& member_of(const json& node, const std::string& key) {
  static const json none;
  if (!node.is_object()) return none;
  const auto it = node.find(key);
  return it == node.end() ? none : *it;
}

std::optional<double> number_of(const json& node) {
  if (node.is_number()) return node.get<double>();
  return std::nullopt;
}

struct ValueWalk {
  std::vector<store::CalibratedValue>& out;
  std::string model;

  // One value `node` (a number, or a vector, matrix or object of them) under `quantity`, with
  // its model uncertainty node and budget node at the same place.
  void walk(const std::string& axis, const std::string& quantity, const json& node,
            const json& uncertainty, const json& budget) {
    if (node.is_number() && !node.is_boolean()) {
      store::CalibratedValue v{model, axis, quantity, node.get<double>(), {}, {}, {}};
      v.u = number_of(uncertainty);
      if (budget.is_object()) {
        if (const auto combined = number_of(member_of(budget, "combined"))) v.u = combined;
        v.expanded_u = number_of(member_of(budget, "U"));
        v.k = number_of(member_of(budget, "k"));
      }
      out.push_back(std::move(v));
      return;
    }
    if (node.is_array()) {
      for (std::size_t i = 0; i < node.size(); ++i) {
        // A vector of three at the model's level is one element per axis; below, the column.
        const bool per_axis = axis.empty() && node.size() == axis_names.size();
        const std::string element_name =
            node.size() == axis_names.size() ? axis_names[i] : std::to_string(i);
        walk(per_axis ? axis_names[i] : axis, per_axis ? quantity : quantity + "/" + element_name,
             node[i], element_of(uncertainty, i), element_of(budget, i));
      }
      return;
    }
    if (node.is_object())
      for (const auto& [key, member] : node.items())
        walk(axis, quantity + "/" + key, member, member_of(uncertainty, key),
             member_of(budget, key));
  }

  // A model's object: its values, then the budget's quantities that are no value of its own
  // (the tumble's scale factor per m/s^2).
  void model_object(const std::string& axis, const json& object) {
    const json& uncertainty = member_of(object, "uncertainty");
    const json& budget = member_of(object, "uncertainty_budget");
    for (const auto& [key, node] : object.items()) {
      if (not_values().count(key)) continue;
      walk(axis, key, node, member_of(uncertainty, key), member_of(budget, key));
    }
    if (budget.is_object())
      for (const auto& [key, entry] : budget.items()) {
        if (object.contains(key) || !entry.is_object() || !entry.contains("value")) continue;
        walk(axis, key, entry.at("value"), nullptr, entry);
      }
    second_order(object);
  }

  // The extended matrix's second-order terms: one value per channel and term.
  void second_order(const json& object) {
    const json& terms = member_of(object, "second_order");
    if (!terms.is_array()) return;
    for (const json& term : terms) {
      const json& channel = member_of(term, "channel");
      const json& name = member_of(term, "term");
      const auto value = number_of(member_of(term, "coefficient_v_per_g2"));
      if (!channel.is_string() || !name.is_string() || !value) continue;
      std::string axis = channel.get<std::string>();
      if (axis.rfind("u_", 0) == 0) axis = axis.substr(2);
      for (char& c : axis) c = char(std::toupper(static_cast<unsigned char>(c)));
      out.push_back({model,
                     axis,
                     "coefficient_v_per_g2/" + name.get<std::string>(),
                     *value,
                     number_of(member_of(term, "uncertainty_v_per_g2")),
                     {},
                     {}});
    }
  }
};

std::string string_member(const json& object, const char* key) {
  const json& v = member_of(object, key);
  return v.is_string() ? v.get<std::string>() : std::string();
}

// Each instrument of the bench config (stages, meters, and any other list or object of named
// instruments, in the config's order) with its asset number, its identity when opened, and
// what the check at submission found.
std::vector<store::RunEquipment> equipment_of(const records::RunInfo& info) {
  std::vector<store::RunEquipment> out;
  const json bench = info.bench.value_or(json(nullptr));
  const json checked = info.equipment ? member_of(*info.equipment, "instruments") : json(nullptr);
  std::set<std::string> seen;
  const auto add = [&](const json& instrument) {
    const std::string name = string_member(instrument, "name");
    if (name.empty() || !seen.insert(name).second) return;
    store::RunEquipment e;
    e.instrument = name;
    e.asset_number = string_member(instrument, "asset");
    if (info.instruments)
      if (const auto it = info.instruments->find(name); it != info.instruments->end())
        e.identity = it->second;
    const json& check = member_of(checked, name);
    if (check.is_object()) {
      if (const std::string asset = string_member(check, "asset"); !asset.empty())
        e.asset_number = asset;
      e.due_date = string_member(check, "due_date");
      e.past_due = member_of(check, "past_due").is_boolean() && check.at("past_due").get<bool>();
    }
    out.push_back(std::move(e));
  };
  if (!bench.is_object()) return out;
  for (const char* list : {"stages", "meters"})
    if (const json& l = member_of(bench, list); l.is_array())
      for (const json& instrument : l) add(instrument);
  for (const auto& [key, node] : bench.items()) {
    if (key == "stages" || key == "meters") continue;
    if (node.is_array()) {
      for (const json& instrument : node)
        if (instrument.is_object() && instrument.contains("endpoint")) add(instrument);
    } else if (node.is_object() && node.contains("endpoint")) {
      add(node);
    }
  }
  return out;
}

}  // namespace

std::string bench_id_of(std::string_view bench_name) {
  if (!bench_name.empty()) return std::string(bench_name);
  char host[256] = {};
  if (::gethostname(host, sizeof host - 1) != 0 || host[0] == '\0') return "localhost";
  return host;
}

std::string bench_id_of(const instruments::BenchConfig& bench) { return bench_id_of(bench.name); }

std::vector<store::CalibratedValue> calibrated_values(const json& calibration) {
  std::vector<store::CalibratedValue> out;
  if (!calibration.is_object()) return out;
  if (const json& axes = member_of(calibration, "axes"); axes.is_object())
    for (const auto& [axis, models] : axes.items()) {
      if (!models.is_object()) continue;
      for (const auto& [model, object] : models.items())
        if (object.is_object()) ValueWalk{out, model_name(model)}.model_object(axis, object);
    }
  for (const auto& [key, object] : calibration.items()) {
    if (key == "axes" || key == "three_axis_model" || key == "conditions" || !object.is_object())
      continue;
    ValueWalk{out, model_name(key)}.model_object("", object);
  }
  return out;
}

bool recordable_run_directory(const fs::path& dir) {
  try {
    const records::RunInfo info = records::read_run_info(dir / "run.json");
    return !info.started.empty() && info.state != "queued" && info.state != "created";
  } catch (const std::exception&) {
    return false;
  }
}

store::StoredRun stored_run_from_directory(const fs::path& dir,
                                           std::string_view fallback_bench_id) {
  records::RunInfo info;
  try {
    info = records::read_run_info(dir / "run.json");
  } catch (const std::exception& e) {
    throw StoredRunError(e.what());
  }
  store::StoredRun run;
  const json bench = info.bench.value_or(json(nullptr));
  const std::string name = string_member(bench, "name");
  run.bench_id = name.empty() ? bench_id_of(fallback_bench_id) : name;
  run.run_id = info.id.empty() ? dir.filename().string() : info.id;
  const json sequence = info.sequence.value_or(json(nullptr));
  const json& metadata = member_of(sequence, "metadata");
  run.dut_serial = string_member(member_of(metadata, "dut"), "serial");
  run.sequence_name = string_member(sequence, "name");
  run.state = info.state;
  run.started_utc = info.started;
  run.ended_utc = info.ended.value_or("");
  run.equipment = equipment_of(info);
  run.equipment_override = info.equipment && member_of(*info.equipment, "override").is_boolean() &&
                           info.equipment->at("override").get<bool>();
  run.conditions = info.unknown.contains("conditions") ? info.unknown.at("conditions") : nullptr;
  const fs::path calibration_file = dir / "calibration.json";
  if (const std::optional<std::string> text = base::read_file(calibration_file)) {
    json calibration;
    try {
      // The per-position residuals are no values (not_values): a tree of what is read.
      calibration = jsonio::parse_without_member(*text, "residuals");
    } catch (const jsonio::JsonInputError& e) {
      throw StoredRunError(calibration_file.string() + ":" + e.located());
    }
    run.values = calibrated_values(calibration);
    run.calibration_sha256 = sha256_hex(*text);
    if (run.conditions.is_null() && calibration.contains("conditions"))
      run.conditions = calibration.at("conditions");
  }
  // The measured conditions (the environment sensor's records), from the journal itself.
  if (const fs::path journal = dir / "journal.jsonl";
      run.conditions.is_null() && fs::exists(journal))
    run.conditions = records::run_conditions_json(journal);
  return run;
}

std::string sha256_hex(std::string_view bytes) {
  unsigned char digest[EVP_MAX_MD_SIZE];
  unsigned int length = 0;
  if (EVP_Digest(bytes.data(), bytes.size(), digest, &length, EVP_sha256(), nullptr) != 1)
    throw std::runtime_error("SHA-256 is not available from OpenSSL");
  static constexpr char hex[] = "0123456789abcdef";
  std::string out;
  out.reserve(2 * length);
  for (unsigned int i = 0; i < length; ++i) {
    out += hex[digest[i] >> 4];
    out += hex[digest[i] & 0xf];
  }
  return out;
}

void prepare_sha256() { sha256_hex({}); }

}  // namespace calbench::daemon
