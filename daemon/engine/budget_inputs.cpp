#include "budget_inputs.hpp"

#include <cmath>

namespace calbench::daemon {

namespace {

void apply_meter(calibration::TypeBInputs& t, std::optional<double> range_v, double nplc,
                 bool autozero) {
  t.meter_range_v = range_v.value_or(0.0);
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

calibration::CalibrationOptions calibration_options_for_run(const nlohmann::json& run) {
  calibration::CalibrationOptions options;
  if (!run.is_object()) return options;
  if (const auto b = run.find("bench"); b != run.end() && b->is_object()) {
    try {
      options.type_b = instruments::parse_bench_config(b->dump(), "run.json#/bench").uncertainty_inputs;
    } catch (const std::exception&) {
      // An old or hand-edited run.json: the budget falls back to the 34401A defaults.
    }
  }
  const nlohmann::json meter =
      run.value("sequence", nlohmann::json::object()).value("meter", nlohmann::json::object());
  if (!meter.is_object()) return options;
  std::optional<double> range_v;  // absent or "auto": autorange, as the sequence means it
  if (const auto r = meter.find("range_v"); r != meter.end() && r->is_number())
    range_v = r->get<double>();
  const auto nplc = meter.find("nplc");
  const auto autozero = meter.find("autozero");
  apply_meter(options.type_b, range_v,
              nplc != meter.end() && nplc->is_number() ? nplc->get<double>() : 10.0,
              !(autozero != meter.end() && autozero->is_string() && *autozero == "off"));
  return options;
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
