// Sequence files, format "calbench.sequence/1": what a campaign does, step by step. The JSON
// Schema (sequences/sequence.schema.json, embedded in the library) fixes the structure; the
// checks here add what needs the bench config (stages, channels, soft limits) and the 34401A's
// limits. Parsing yields value types that the daemon's engine executes.
//
// Every error names the file, the JSON Pointer of the field and the reason, and all of them are
// reported at once: the engine must never discover at 3 a.m. what could have been said at submit.
#pragma once

#include <filesystem>
#include <nlohmann/json_fwd.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <utility>
#include <variant>
#include <vector>

#include "calbench/base/problems_error.hpp"
#include "calbench/calibration/types.hpp"

namespace calbench::instruments {
struct BenchConfig;
}

namespace calbench::sequences {

inline constexpr std::string_view schema_id = "calbench.sequence/1";

// The 34401A's limits that a sequence is checked against (instruments.md).
inline constexpr int max_readings = 512;  // reading memory
inline constexpr double nplc_values[] = {0.02, 0.2, 1, 10, 100};
inline constexpr double dc_ranges_v[] = {0.1, 1, 10, 100, 1000};
inline constexpr double max_trigger_delay_s = 3600;

// Caps on what one sequence may ask for: the plan is held in memory and a campaign must end.
inline constexpr int max_positions = 10'000;
inline constexpr long long max_total_readings = 1'000'000;  // samples x positions + dwells
inline constexpr double max_duration_s = 7 * 86400.0;       // estimated, a lower bound

struct ValidationError {
  std::string source;   // file name or label, e.g. "paper-3axis.json"
  std::string pointer;  // RFC 6901 JSON Pointer of the field, "" for the whole document
  std::string reason;
  // "paper-3axis.json: /steps/3/count: must be >= 1" ("/" for the whole document).
  std::string to_string() const;
  nlohmann::json to_json() const;  // {"source", "pointer", "reason"} for the HTTP API
  bool operator==(const ValidationError&) const = default;
};

// Thrown by parse_sequence and load_sequence; what() lists every error, one per line.
class SequenceError : public base::ProblemsError<ValidationError> {
 public:
  explicit SequenceError(std::vector<ValidationError> errors);
  const std::vector<ValidationError>& errors() const { return problems(); }
};

enum class Autozero { on, off, once };
std::string_view name_of(Autozero autozero);  // "on", "off", "once"
std::optional<Autozero> autozero_from_name(std::string_view name);

struct MeterSettings {
  std::optional<double> range_v;  // nullopt = autorange
  std::optional<double> resolution_v;
  double nplc = 10;
  int samples_per_position = 5;
  Autozero autozero = Autozero::on;
  std::optional<double> trigger_delay_s;  // nullopt = auto
};

// Each value, when present, replaces the bench config's value for every stage.
struct MotionOverrides {
  std::optional<double> speed_deg_per_s, acceleration_deg_per_s2, settle_s, tolerance_deg;
};

// The device under test as the sequence names it (metadata.dut): its serial in the record
// store, and with `register`, what to add it with when the store does not know it.
struct DutReference {
  std::string serial;
  bool register_unknown = false;
  std::string manufacturer, model, owner, customer, notes;
};

struct Metadata {
  std::string operator_name, sensor_serial, notes;
  std::optional<DutReference> dut;  // nullopt: the sequence names no DUT (sensor_serial is text)
  bool equipment_override = false;  // run with equipment past its due date
};

struct HomeStep {
  std::vector<std::string> stages;  // the bench's stages, in its order, when omitted
};

struct MoveStep {
  std::string stage;
  double position_deg = 0;
};

struct SweepStep {
  std::string stage;
  calibration::Axis axis = calibration::Axis::x;  // the axis under test
  double start_deg = 0;  // tumble angle of the axis under test: 0 = it points up
  double step_deg = 0;
  int count = 0;
  int direction = +1;                       // +1 positive, -1 negative
  std::vector<calibration::Axis> channels;  // the bench's channels (x, y, z) when omitted
  // Tumble angle of position k (0 .. count-1): start_deg + direction * k * step_deg.
  double angle_deg(int k) const { return start_deg + direction * k * step_deg; }
};

struct DwellStep {
  int readings = 0;
  std::vector<calibration::Axis> channels;  // the bench's channels (x, y, z) when omitted
  std::string label;
};

struct PromptStep {
  std::string message;
};

struct ParkStep {
  // In the bench's stage order; every stage -> 0 when omitted.
  std::vector<std::pair<std::string, double>> positions_deg;
};

using Step = std::variant<HomeStep, MoveStep, SweepStep, DwellStep, PromptStep, ParkStep>;
std::string_view name_of(const Step& step);  // the file's "type": "home", "move", "sweep", ...

struct Sequence {
  std::string name;
  Metadata metadata;
  MeterSettings meter;
  MotionOverrides motion;
  std::vector<Step> steps;
  std::string source;     // the file name or label given
  std::string json_text;  // the text as given, for run.json

  // Positions measured by the whole sequence: sum of sweep counts, plus one per dwell.
  int position_count() const;
};

// Validates against the schema and the bench; throws SequenceError with every error.
Sequence parse_sequence(std::string_view json_text, std::string_view source,
                        const instruments::BenchConfig& bench);
// As parse_sequence; source is the path as given. An unreadable file is one error with pointer "".
Sequence load_sequence(const std::filesystem::path& file, const instruments::BenchConfig& bench);
// Every error, empty when the sequence is valid; never throws for bad input.
std::vector<ValidationError> validate_sequence(std::string_view json_text, std::string_view source,
                                               const instruments::BenchConfig& bench);

std::string_view sequence_schema_text();  // the embedded schema

}  // namespace calbench::sequences
