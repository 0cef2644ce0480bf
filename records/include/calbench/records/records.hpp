// The run journal's records as value types, and their JSON form: the one place that knows the
// journal's keys. Every consumer (the engine's resume, the manager's status, the derived files,
// the report, the simulator's replay) reads records through these types, never by string key.
//
// Backward compatible: every journal line written by calbenchd since the first release reads
// (the commanded angles of an old reading are in `sweep_deg` / `index_deg`; an old start record
// has no bench setup); a record of a type this version does not know reads as Unknown and is
// written back unchanged.
//
// Angles: `commanded_deg` is where the engine told a stage to go (EPICS VAL), `measured_deg`
// where the stage said it arrived (EPICS RBV), both by the stage's role (sweep, index).
#pragma once

#include <array>
#include <cstddef>
#include <nlohmann/json.hpp>
#include <optional>
#include <stdexcept>
#include <string>
#include <string_view>
#include <variant>
#include <vector>

#include "calbench/calibration/noise.hpp"
#include "calbench/calibration/types.hpp"

namespace calbench::records {

// A record of the wrong shape: the JSON pointer of the value and why ("/position", "expected a
// whole number").
class RecordError : public std::runtime_error {
 public:
  RecordError(std::string pointer, const std::string& reason);
  const std::string& pointer() const { return pointer_; }
  const std::string& reason() const { return reason_; }

 private:
  std::string pointer_, reason_;
};

// --- the configuration in effect (start and resumed records) --------------------------------

struct StageSetup {
  std::string name;
  std::string role;  // "sweep" or "index"
  std::string endpoint;
  double counts_per_deg = 0;
  // In effect: the sequence's motion overrides, else the bench config's values.
  double speed_deg_per_s = 0;
  double acceleration_deg_per_s2 = 0;
  double tolerance_deg = 0;
  double settle_s = 0;
  bool operator==(const StageSetup&) const = default;
};

struct MeterSetup {
  std::string name;
  std::string endpoint;
  calibration::Axis channel = calibration::Axis::x;
  bool reference = false;  // reads the single-element reference of `channel` (ref_x..)
  double timeout_s = 0;
  // The sequence's meter settings as the meter was configured.
  std::optional<double> range_v;  // nullopt: autorange
  std::optional<double> resolution_v;
  double nplc = 10;
  double integration_s = 0;  // nplc / mains frequency
  int samples_per_position = 1;
  std::string autozero = "on";            // on, off, once
  std::optional<double> trigger_delay_s;  // nullopt: the meter's automatic delay
  bool operator==(const MeterSetup&) const = default;
};

struct BenchSetup {
  std::string name;
  double mains_frequency_hz = 50;
  std::optional<double> time_scale;  // present for a simulated bench
  std::vector<StageSetup> stages;    // the sweep stage first
  std::vector<MeterSetup> meters;
  bool operator==(const BenchSetup&) const = default;
};

// --- the records -----------------------------------------------------------------------------

struct Start {
  std::string run;
  double time_unix_s = 0;  // every reading's time_s counts from it
  std::size_t total_positions = 0;
  std::string software_version;     // empty in journals before the records library
  std::optional<BenchSetup> bench;  // nullopt in journals before the records library
  bool operator==(const Start&) const = default;
};

struct ChannelSamples {
  std::string meter;
  std::vector<double> samples_v;  // overload readings (9.9E37) excluded
  std::size_t overloads = 0;
  bool operator==(const ChannelSamples&) const = default;
};

// Degrees of the two stages by role; index 0 on a bench without an index stage.
struct StageAngles {
  double sweep_deg = 0;
  double index_deg = 0;
  bool operator==(const StageAngles&) const = default;
};

struct Reading {
  std::size_t step = 0;
  std::size_t position = 0;
  std::optional<calibration::Axis> axis;  // the axis under test; none for a dwell
  std::optional<double> angle_deg;        // its tumble angle, 0 = up
  bool dwell = false;
  StageAngles commanded_deg;
  StageAngles measured_deg;
  std::optional<double> tolerance_deg;      // the in-position tolerance applied
  std::optional<calibration::Vector3> f_g;  // specific force from the measured angles
  std::array<std::optional<ChannelSamples>, 3> channels{};  // u_x, u_y, u_z
  // ref_x, ref_y, ref_z: one element of the multisensor read beside the sum (the noise gain);
  // never a row of readings.csv nor an input of the calibration.
  std::array<std::optional<ChannelSamples>, 3> reference_channels{};
  double time_s = 0;  // since the run's start
  bool operator==(const Reading&) const = default;
};

// An instrument exchange that failed (one attempt of the bounded retry).
struct InstrumentFault {
  std::optional<std::size_t> step, position;
  std::string phase;  // open, configure, measure, move, home, recover
  std::string instrument;
  std::string command;
  std::string error;
  int attempt = 0;  // 0: not recorded (hand-written replay journals)
  bool retryable = false;
  double retry_in_s = 0;
  bool operator==(const InstrumentFault&) const = default;
};
struct Fault : InstrumentFault {};       // a meter's
struct StageFault : InstrumentFault {};  // a stage's

struct Rehome {
  std::string stage;
  std::optional<std::size_t> step, position;
  std::string reason;
  bool operator==(const Rehome&) const = default;
};

// A latched drive alarm reset when a run starts or resumes (the operator's acknowledgement).
struct AlarmReset {
  std::string stage;
  std::string alarm;
  bool operator==(const AlarmReset&) const = default;
};

struct Overload {
  std::size_t step = 0, position = 0;
  std::string instrument;
  std::size_t readings = 0;
  std::string error;
  bool operator==(const Overload&) const = default;
};

struct Pause {
  bool operator==(const Pause&) const = default;
};
struct Resume {
  bool operator==(const Resume&) const = default;
};

struct Prompt {
  std::size_t step = 0;
  std::string message;
  bool operator==(const Prompt&) const = default;
};

struct Ack {
  std::size_t step = 0;
  bool operator==(const Ack&) const = default;
};

struct SweepComplete {
  std::size_t step = 0;
  std::size_t first_position = 0, last_position = 0;
  nlohmann::json calibration;  // the calibration JSON (calbench.calibration/1), or null
  std::optional<std::string> not_computed;  // why there is none
  bool operator==(const SweepComplete&) const = default;
};

struct Resumed {
  std::size_t done = 0, total = 0;
  std::optional<BenchSetup> bench;  // the configuration of this session
  bool operator==(const Resumed&) const = default;
};

// How the campaign stopped: the state it stopped in and why ("" when nothing went wrong).
struct RunStop {
  std::string state;
  std::string error;
  bool operator==(const RunStop&) const = default;
};
// The daemon stopped (SIGTERM, a journal that could not be written): the run is resumable. Its
// state is "interrupted".
struct Shutdown : RunStop {};
// The run ended: completed, aborted or failed.
struct End : RunStop {};

// The room's conditions as the bench's environment sensor read them (a T/RH transmitter,
// instruments/environment_sensor.hpp): at the start and the end of every sweep, and every N
// positions when the bench config asks. Journals without an environment sensor have none.
struct Conditions {
  std::string instrument;  // the sensor's configured name
  double temperature_degc = 0;
  std::optional<double> relative_humidity_pct;  // nullopt: a temperature-only transmitter
  // Where in the run: "sweep_start" (before the sweep's first position), "sweep_end" (after its
  // last), "positions" (before every N-th position, the bench's read_every_positions).
  std::string when;
  std::optional<std::size_t> step, position;  // the position it was read before or after
  double time_s = 0;                          // since the run's start, as a reading's
  bool operator==(const Conditions&) const = default;
};

// A record type this version does not know: kept whole.
struct Unknown {
  std::string type;
  nlohmann::json json;
  bool operator==(const Unknown&) const = default;
};

using Body =
    std::variant<Start, Reading, Fault, StageFault, Rehome, AlarmReset, Overload, Pause, Resume,
                 Prompt, Ack, SweepComplete, Resumed, Shutdown, End, Conditions, Unknown>;

struct Record {
  Body body;
  std::string time;  // ISO 8601 UTC, set by the journal writer when empty
  bool operator==(const Record&) const = default;

  template <class T>
  const T* get() const {
    return std::get_if<T>(&body);
  }
};

// The journal's "type" of a record: "start", "reading", ..., or Unknown's own.
std::string_view name_of(const Body& body);

nlohmann::json to_json(const Record& record);
// Throws RecordError (pointer and reason) for a record of the wrong shape.
Record record_from_json(const nlohmann::json& json);

nlohmann::json to_json(const BenchSetup& bench);
BenchSetup bench_setup_from_json(const nlohmann::json& json, const std::string& pointer = "");

// One journal line (no newline): invalid UTF-8 in an instrument's error text is replaced,
// never a reason to lose the record.
std::string to_line(const Record& record);

// The channel's key in a reading and a readings CSV: "u_x", "u_y", "u_z".
std::string channel_key(calibration::Axis channel);
// The key of its single-element reference in a reading: "ref_x", "ref_y", "ref_z".
std::string reference_key(calibration::Axis channel);

// --- derived from readings --------------------------------------------------------------------

// A channel's mean and sample standard deviation (NaN below 2 samples): the calibration's own.
using calibration::mean_of;
using calibration::sample_std_dev_of;

// readings.csv, one row per position (docs/file-formats.md "Run directory"). The numbers are
// written with 12 significant digits; calibration_row() gives the same numbers as parsing the row
// back, so a calibration from the records equals `calbench calibrate readings.csv` exactly.
std::string_view readings_csv_header();                // with its newline
std::string readings_csv_row(const Reading& reading);  // with its newline
// The readings CSV row as the calibration module reads it; line: its 1-based line in the file.
calibration::Reading calibration_row(const Reading& reading, std::size_t line);

}  // namespace calbench::records

namespace calbench::records {

// A run's conditions records in a few numbers (bounded, like the rest of the summary): the
// extremes, the mean and where in the run the first and the last were read. conditions.hpp
// has its JSON form.
struct ConditionsSummary {
  std::string instrument;  // the sensor's (the latest record's)
  std::size_t count = 0;
  double temperature_min_degc = 0, temperature_max_degc = 0, temperature_sum_degc = 0;
  std::size_t humidity_count = 0;
  double humidity_min_pct = 0, humidity_max_pct = 0, humidity_sum_pct = 0;
  double first_time_s = 0, last_time_s = 0;

  void add(const Conditions& c);
  double temperature_mean_degc() const { return count ? temperature_sum_degc / double(count) : 0; }
  std::optional<double> humidity_mean_pct() const {
    return humidity_count ? std::optional(humidity_sum_pct / double(humidity_count)) : std::nullopt;
  }
  bool operator==(const ConditionsSummary&) const = default;
};

// What a run's journal says, accumulated record by record (bounded: a set of position numbers,
// the latest calibration): the resume point, the state, the status.
struct JournalSummary {
  std::optional<Start> start;
  std::optional<BenchSetup> bench;  // the latest start's or resumed's
  std::vector<bool> measured;       // by position
  std::size_t measured_count = 0;
  std::vector<std::size_t> acknowledged_steps;
  nlohmann::json calibration;  // the latest sweep_complete's, null before
  std::string last_error;      // of the latest fault, stage_fault or end
  // The state of the `end` record after the last `resumed` one (a resumed failed run is
  // running again); nullopt: none, the run is interrupted.
  std::optional<std::string> end_state;
  std::size_t records = 0;
  // The conditions records' extremes and means; nullopt: the journal has none (no sensor).
  std::optional<ConditionsSummary> conditions;

  void add(const Record& record);
  bool is_measured(std::size_t position) const {
    return position < measured.size() && measured[position];
  }
  bool is_acknowledged(std::size_t step) const;
};

}  // namespace calbench::records
