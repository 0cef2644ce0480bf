#include "budget_inputs.hpp"

#include <algorithm>
#include <cmath>
#include <cstdio>
#include <optional>
#include <string>
#include <utility>

namespace calbench::daemon {

namespace {

void apply_meter(calibration::TypeBInputs& t, std::optional<double> range_v, double nplc,
                 bool autozero) {
  t.meter_range_v = range_v.value_or(0.0);
  // Autorange: each reading on the range the meter chose for it, each range its own errors.
  t.meter_autorange = !range_v.has_value();
  t.meter_nplc = nplc;
  t.meter_autozero = autozero;
}

std::vector<std::string> meter_names(const instruments::BenchConfig& bench) {
  std::vector<std::string> names;
  for (const auto& m : bench.meters) names.push_back(m.name);
  return names;
}

struct HeldCertificate {
  std::string instrument, asset, number;
  std::vector<calibration::MeterCertificate::OnRange> ranges;
};

// Every meter's certificate as run.json's equipment holds it; empty unless every meter has one
// that may be used (not past due, stating a DC voltage range).
std::vector<HeldCertificate> held_certificates(const nlohmann::json& equipment,
                                               const std::vector<std::string>& meters) {
  if (meters.empty() || !equipment.is_object()) return {};
  const auto instruments = equipment.find("instruments");
  if (instruments == equipment.end() || !instruments->is_object()) return {};
  std::vector<HeldCertificate> held;
  for (const std::string& name : meters) {
    const auto entry = instruments->find(name);
    if (entry == instruments->end() || !entry->is_object()) return {};
    const auto text = [&](const char* key) {
      const auto it = entry->find(key);
      return it != entry->end() && it->is_string() ? it->get<std::string>() : std::string();
    };
    const auto past_due = entry->find("past_due");
    if (past_due != entry->end() && *past_due != false) return {};
    const auto stated = entry->find("stated_uncertainty");
    if (text("certificate_number").empty() || stated == entry->end()) return {};
    HeldCertificate h{name, text("asset"), text("certificate_number"), {}};
    try {
      h.ranges = stated_dc_voltage(*stated, "run.json");
    } catch (const std::invalid_argument&) {
      return {};  // checked at submit; a hand-edited run.json falls back to the data sheet
    }
    if (h.ranges.empty()) return {};
    held.push_back(std::move(h));
  }
  return held;
}

}  // namespace

std::vector<calibration::MeterCertificate::OnRange> stated_dc_voltage(const nlohmann::json& stated,
                                                                      std::string_view where) {
  using calibration::MeterCertificate;
  std::vector<MeterCertificate::OnRange> out;
  const auto refuse = [&](const std::string& pointer, const std::string& why) {
    throw std::invalid_argument(std::string(where) + ": /stated_uncertainty" + pointer + " " + why);
  };
  if (stated.is_null()) return out;
  if (!stated.is_object()) refuse("", "is not an object");
  const auto terms = stated.find("terms");
  if (terms == stated.end() || terms->is_null()) return out;
  if (!terms->is_object()) refuse("/terms", "is not an object");
  const auto dc = terms->find("dc_voltage");
  if (dc == terms->end()) return out;
  if (!dc->is_array()) refuse("/terms/dc_voltage", "is not an array");
  for (std::size_t i = 0; i < dc->size(); ++i) {
    const nlohmann::json& e = (*dc)[i];
    const std::string at = "/terms/dc_voltage/" + std::to_string(i);
    if (!e.is_object()) refuse(at, "is not an object");
    const auto number = [&](const char* key) {
      const auto it = e.find(key);
      if (it == e.end() || !it->is_number())
        refuse(at + "/" + key, it == e.end() ? "is missing" : "is not a number");
      return it->get<double>();
    };
    MeterCertificate::OnRange r;
    r.range_v = number("range_v");
    if (autorange_v(r.range_v) != r.range_v || !(r.range_v > 0))
      refuse(at + "/range_v", "is not a range of the 34401A (0.1, 1, 10, 100 or 1000 V)");
    r.expanded.reading_fraction = number("reading_fraction");
    r.expanded.range_fraction = number("range_fraction");
    if (!(r.expanded.reading_fraction >= 0) || !std::isfinite(r.expanded.reading_fraction))
      refuse(at + "/reading_fraction", "is not a fraction >= 0");
    if (!(r.expanded.range_fraction >= 0) || !std::isfinite(r.expanded.range_fraction))
      refuse(at + "/range_fraction", "is not a fraction >= 0");
    r.coverage_factor = number("k");
    if (!(r.coverage_factor > 0) || !std::isfinite(r.coverage_factor))
      refuse(at + "/k", "is not a coverage factor above 0");
    for (const auto& earlier : out)
      if (earlier.range_v == r.range_v) refuse(at + "/range_v", "gives a range a second time");
    out.push_back(r);
  }
  return out;
}

std::optional<calibration::MeterCertificate> meter_certificate_of(
    const nlohmann::json& equipment, const std::vector<std::string>& meters) {
  const std::vector<HeldCertificate> held = held_certificates(equipment, meters);
  if (held.empty()) return std::nullopt;
  calibration::MeterCertificate m;
  for (const auto& first : held.front().ranges) {
    // The largest standard uncertainty at a full-scale reading among the meters' certificates.
    std::optional<calibration::MeterCertificate::OnRange> worst;
    for (const HeldCertificate& h : held) {
      const auto it = std::find_if(h.ranges.begin(), h.ranges.end(),
                                   [&](const auto& r) { return r.range_v == first.range_v; });
      if (it == h.ranges.end()) {
        worst.reset();
        break;
      }
      const auto u_full_scale = [](const calibration::MeterCertificate::OnRange& r) {
        return (r.expanded.reading_fraction + r.expanded.range_fraction) / r.coverage_factor;
      };
      if (!worst || u_full_scale(*it) > u_full_scale(*worst)) worst = *it;
    }
    if (worst) m.ranges.push_back(*worst);
  }
  if (m.ranges.empty()) return std::nullopt;
  m.source = held.size() == 1 ? "certificate " : "certificates ";
  for (std::size_t i = 0; i < held.size(); ++i)
    m.source += (i ? ", " : "") + held[i].number + " (" +
                (held[i].asset.empty() ? held[i].instrument
                                       : "asset " + held[i].asset + ", " + held[i].instrument) +
                ")";
  if (held.size() > 1) m.source += ", the largest U of them";
  return m;
}

std::vector<std::string> instruments_using_certificate(const nlohmann::json& equipment,
                                                       const std::vector<std::string>& meters) {
  if (!meter_certificate_of(equipment, meters)) return {};
  return meters;
}

calibration::CalibrationOptions calibration_options_for(const instruments::BenchConfig& bench,
                                                        const sequences::MeterSettings& meter) {
  calibration::CalibrationOptions options;
  options.type_b = bench.uncertainty_inputs;
  apply_meter(options.type_b, meter.range_v, meter.nplc,
              meter.autozero != sequences::Autozero::off);
  return options;
}

calibration::CalibrationOptions calibration_options_for(const instruments::BenchConfig& bench,
                                                        const sequences::MeterSettings& meter,
                                                        const nlohmann::json& equipment) {
  calibration::CalibrationOptions options = calibration_options_for(bench, meter);
  options.type_b.meter_certificate = meter_certificate_of(equipment, meter_names(bench));
  return options;
}

RunJsonError::RunJsonError(std::string_view file, std::string pointer, const std::string& problem)
    : std::runtime_error(std::string(file) + ": " + (pointer.empty() ? "the document" : pointer) +
                         " " + problem),
      pointer_(std::move(pointer)) {}

calibration::CalibrationOptions calibration_options_for_run(const records::RunInfo& run,
                                                            std::string_view file) {
  using nlohmann::json;
  calibration::CalibrationOptions options;
  std::vector<std::string> meters;
  // A daemon without a bench config text writes "bench": null.
  if (run.bench && run.bench->is_object()) {
    try {
      const instruments::BenchConfig bench =
          instruments::parse_bench_config(run.bench->dump(), "run.json#/bench");
      options.type_b = bench.uncertainty_inputs;
      meters = meter_names(bench);
    } catch (const std::exception&) {
      // An old or hand-edited bench: the budget falls back to the 34401A defaults.
    }
  }
  // Which certificates fed the run's budget is run.json's: the same budget without the store.
  if (run.equipment)
    options.type_b.meter_certificate = meter_certificate_of(*run.equipment, meters);
  // No sequence or no meter: the sequence's defaults (autorange, NPLC 10, autozero on). The
  // meter object is the sequence format's (sequences/), which run.json holds as submitted.
  const json* meter = nullptr;
  if (run.sequence) {
    if (const auto it = run.sequence->find("meter"); it != run.sequence->end()) {
      if (!it->is_object()) throw RunJsonError(file, "/sequence/meter", "is not an object");
      meter = &*it;
    }
  }
  const auto setting = [&](const char* key) -> const json* {
    if (!meter) return nullptr;
    const auto it = meter->find(key);
    return it == meter->end() ? nullptr : &*it;
  };
  const std::string at = "/sequence/meter/";
  std::optional<double> range_v;  // absent or "auto": autorange, as the sequence means it
  if (const json* r = setting("range_v")) {
    if (r->is_number())
      range_v = r->get<double>();
    else if (*r != "auto")
      throw RunJsonError(file, at + "range_v", "is not a number of volts or \"auto\"");
  }
  double nplc = 10.0;
  if (const json* n = setting("nplc")) {
    if (!n->is_number()) throw RunJsonError(file, at + "nplc", "is not a number");
    nplc = n->get<double>();
  }
  bool autozero = true;
  if (const json* a = setting("autozero")) {
    if (!a->is_string()) throw RunJsonError(file, at + "autozero", "is not a string");
    autozero = *a != "off";
  }
  apply_meter(options.type_b, range_v, nplc, autozero);
  return options;
}

calibration::CalibrationOptions calibration_options_for_run(const nlohmann::json& run,
                                                            std::string_view file) {
  records::RunInfo info;
  try {
    info = records::run_info_from_json(run);
  } catch (const records::RecordError& e) {
    // run_info_from_json's reasons say what the value should have been ("expected an object").
    const std::string_view expected = "expected ";
    const std::string reason = e.reason().rfind(expected, 0) == 0
                                   ? "is not " + e.reason().substr(expected.size())
                                   : "is not what run.json holds: " + e.reason();
    throw RunJsonError(file, e.pointer(), reason);
  }
  return calibration_options_for_run(info, file);
}

void apply_measured_conditions(calibration::TypeBInputs& t, const MeasuredConditions& measured) {
  if (!measured.so_far || measured.so_far->count == 0) return;
  const records::ConditionsSummary& c = *measured.so_far;
  const double accuracy_degc =
      measured.sensor ? measured.sensor->profile.temperature_accuracy_degc : 0.0;
  const double resolution_degc = measured.sensor ? measured.sensor->profile.temperature.scale : 0.0;
  const double spread_degc = c.temperature_max_degc - c.temperature_min_degc;
  t.temperature_c = c.temperature_mean_degc();
  t.temperature_u_c =
      std::sqrt(accuracy_degc * accuracy_degc / 3.0 + resolution_degc * resolution_degc / 12.0 +
                spread_degc * spread_degc / 12.0);
  char text[160];
  std::snprintf(text, sizeof text, "%zu readings, %.2f..%.2f deg C", c.count,
                c.temperature_min_degc, c.temperature_max_degc);
  std::string source = "measured by " + c.instrument + " (" + text + "); u from ";
  if (measured.sensor && accuracy_degc > 0) {
    std::snprintf(text, sizeof text, "its accuracy +/-%.3g deg C", accuracy_degc);
    source += text + (" (" + measured.sensor->profile.accuracy_source + "), ");
  } else {
    source += "no stated accuracy, ";
  }
  t.temperature_source = source + "its resolution and the spread over the run";
}

calibration::CalibrationOptions calibration_options_for_run(
    const records::RunInfo& run, const std::optional<records::ConditionsSummary>& measured,
    std::string_view file) {
  calibration::CalibrationOptions options = calibration_options_for_run(run, file);
  if (!measured) return options;
  MeasuredConditions m{std::nullopt, measured};
  if (run.bench && run.bench->is_object()) {
    try {
      m.sensor = instruments::parse_bench_config(run.bench->dump(), "run.json#/bench").environment;
    } catch (const std::exception&) {
      // As above: the budget goes on without the sensor's stated accuracy.
    }
  }
  apply_measured_conditions(options.type_b, m);
  return options;
}

calibration::CalibrationOptions calibration_options_for_run(
    const nlohmann::json& run, const std::optional<records::ConditionsSummary>& measured,
    std::string_view file) {
  calibration::CalibrationOptions options = calibration_options_for_run(run, file);
  if (!measured) return options;
  // The json overload has checked the document; its RunInfo gives the bench.
  return calibration_options_for_run(records::run_info_from_json(run), measured, file);
}

double autorange_v(double max_abs_v) {
  for (double r : {0.1, 1.0, 10.0, 100.0})
    if (max_abs_v <= 1.2 * r) return r;
  return 1000.0;
}

void resolve_autorange(calibration::TypeBInputs& inputs,
                       std::span<const calibration::Position> positions) {
  if (inputs.meter_range_v > 0) return;
  double largest = 0;
  for (const auto& p : positions)
    for (const auto& c : p.channel)
      if (c.count > 0 && std::isfinite(c.mean)) largest = std::max(largest, std::fabs(c.mean));
  inputs.meter_range_v = autorange_v(largest);
}

}  // namespace calbench::daemon
