#include "budget_inputs.hpp"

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

}  // namespace

calibration::CalibrationOptions calibration_options_for(const instruments::BenchConfig& bench,
                                                        const sequences::MeterSettings& meter) {
  calibration::CalibrationOptions options;
  options.type_b = bench.uncertainty_inputs;
  apply_meter(options.type_b, meter.range_v, meter.nplc,
              meter.autozero != sequences::Autozero::off);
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
  // A daemon without a bench config text writes "bench": null.
  if (run.bench && run.bench->is_object()) {
    try {
      options.type_b =
          instruments::parse_bench_config(run.bench->dump(), "run.json#/bench").uncertainty_inputs;
    } catch (const std::exception&) {
      // An old or hand-edited bench: the budget falls back to the 34401A defaults.
    }
  }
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
