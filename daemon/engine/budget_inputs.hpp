// The inputs of a run's uncertainty budget: the Type B inputs the bench config declares
// (`uncertainty_inputs`) with the range, NPLC and autozero the run's sequence measured with.
// Every calibration of a run (sweep_complete, calibration.json, the report, `calbench calibrate
// --run`) is computed with these, so they agree.
#pragma once

#include <nlohmann/json.hpp>
#include <span>
#include <stdexcept>
#include <string>
#include <string_view>
#include <vector>

#include "calbench/calibration/calibrate.hpp"
#include "calbench/instruments/bench_config.hpp"
#include "calbench/records/records.hpp"
#include "calbench/records/run_info.hpp"
#include "calbench/sequences/sequence.hpp"

namespace calbench::daemon {

// meter_range_v 0 in the result stands for autorange: resolved on the data by
// resolve_autorange (the 34401A's range for the largest reading).
calibration::CalibrationOptions calibration_options_for(const instruments::BenchConfig& bench,
                                                        const sequences::MeterSettings& meter);

// A run.json member that is not what run.json holds: what() is "FILE: POINTER problem"
// ("r.json: /sequence is not an object"), pointer() the JSON pointer alone.
class RunJsonError : public std::runtime_error {
 public:
  RunJsonError(std::string_view file, std::string pointer, const std::string& problem);
  const std::string& pointer() const { return pointer_; }

 private:
  std::string pointer_;
};

// The same from a run's info: its `bench` (parsed again; the 34401A defaults when it cannot be,
// as for a run recorded before the bench config declared its inputs) and its sequence's `meter`
// (`range_v` a number or "auto", `nplc` a number, `autozero` a string; each absent: the
// sequence's default). Throws RunJsonError, naming `file` and the pointer, for a `sequence/meter`
// that is neither absent nor an object (null included) and a meter setting of another type.
calibration::CalibrationOptions calibration_options_for_run(const records::RunInfo& run,
                                                            std::string_view file = "run.json");
// The same from a run.json document, read through records::RunInfo: a document that is not a
// run.json (not an object, a `sequence` that is not an object, a `bench` neither null nor an
// object, any known key of another type) throws RunJsonError naming `file` and the pointer.
calibration::CalibrationOptions calibration_options_for_run(const nlohmann::json& run,
                                                            std::string_view file = "run.json");

// The run's measured conditions (the environment sensor's conditions records) and the sensor
// that read them: where a temperature enters the budget, the measured one replaces the declared
// `uncertainty_inputs.temperature.value_c` (the sensor's coefficients stay the declared ones).
struct MeasuredConditions {
  std::optional<instruments::EnvironmentConfig> sensor;  // the bench config's `environment`
  std::optional<records::ConditionsSummary> so_far;      // nullopt: nothing measured (yet)
};
// The temperature: the mean of the readings; its standard uncertainty combines the
// transmitter's accuracy (+/- a, rectangular: a / sqrt 3), its resolution (one count,
// rectangular) and the spread over the run (max - min, rectangular: / sqrt 12). Nothing
// changes without a reading.
void apply_measured_conditions(calibration::TypeBInputs& inputs,
                               const MeasuredConditions& measured);
// calibration_options_for_run with the run's measured conditions applied (the sensor from the
// run's bench config).
calibration::CalibrationOptions calibration_options_for_run(
    const records::RunInfo& run, const std::optional<records::ConditionsSummary>& measured,
    std::string_view file = "run.json");
calibration::CalibrationOptions calibration_options_for_run(
    const nlohmann::json& run, const std::optional<records::ConditionsSummary>& measured,
    std::string_view file = "run.json");

// ---- The meters' own calibration certificates (docs/calibration.md "Equipment certificates") --

// The DC voltage figures of an asset's `stated_uncertainty` ({"source", "terms": {"dc_voltage":
// [{"range_v", "reading_fraction", "range_fraction", "k"}, ...]}}, docs/file-formats.md): per
// range, U = reading_fraction |reading| + range_fraction range at coverage factor k. An empty
// list for null or for terms without "dc_voltage". Throws std::invalid_argument naming `where`,
// the member's pointer inside stated_uncertainty and why (not an object, a range the 34401A does
// not have, a negative fraction, k not above 0, a range given twice).
std::vector<calibration::MeterCertificate::OnRange> stated_dc_voltage(
    const nlohmann::json& stated_uncertainty, std::string_view where);

// The meters' certificates as run.json's `equipment` recorded them at submit (`instruments`:
// per bench instrument its `certificate_number` and `stated_uncertainty`, copied from the record
// store): used where every one of `meter_names` has a certificate, not past due, that states a
// range; on each range every meter's certificate covers, the largest U of them (at full scale)
// is used as its certificate states it. nullopt otherwise (the data sheet for every meter).
std::optional<calibration::MeterCertificate> meter_certificate_of(
    const nlohmann::json& equipment, const std::vector<std::string>& meter_names);
// The instruments of `equipment` whose certificate fed the budget (meter_certificate_of's).
std::vector<std::string> instruments_using_certificate(const nlohmann::json& equipment,
                                                       const std::vector<std::string>& meter_names);

// calibration_options_for with the run's equipment (run.json `equipment`, null: none) applied.
calibration::CalibrationOptions calibration_options_for(const instruments::BenchConfig& bench,
                                                        const sequences::MeterSettings& meter,
                                                        const nlohmann::json& equipment);

// The range a 34401A autoranges to for |reading| up to max_abs_v: the smallest of 0.1, 1, 10,
// 100, 1000 V that holds it with the 20 % overrange.
double autorange_v(double max_abs_v);
void resolve_autorange(calibration::TypeBInputs& inputs,
                       std::span<const calibration::Position> positions);

}  // namespace calbench::daemon
