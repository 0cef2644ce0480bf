// A sequence expanded into what the engine does, in order, on this bench: every stage target
// computed from the kinematics, every measurement position numbered. Pure: no I/O.
#pragma once

#include <map>
#include <optional>
#include <stdexcept>
#include <string>
#include <utility>
#include <vector>

#include "calbench/calibration/types.hpp"

namespace calbench::instruments {
struct BenchConfig;
}
namespace calbench::sequences {
struct Sequence;
}

namespace calbench::daemon {

using StageTargets = std::vector<std::pair<std::string, double>>;  // stage name -> degrees
// The side each stage reaches its target from: +1 moving positively, -1 negatively, 0 either.
// A geared stage's backlash puts it at a slightly different angle for the same target when it
// arrives from the other side: every measured position of a sweep is reached moving in the
// sweep's direction, the index stage's positions moving positively.
using StageSides = std::vector<std::pair<std::string, int>>;

struct PlannedPosition {
  std::size_t index = 0;                  // 0-based over the whole run: the journal's "position"
  std::size_t step = 0;                   // index of the sequence step it belongs to
  std::optional<calibration::Axis> axis;  // the axis under test (sweeps), none for a dwell
  std::optional<double> angle_deg;        // tumble angle of that axis: 0 = pointing up
  StageTargets stage_deg;                 // where every stage stands for this position
  StageSides approach;                    // the side every stage reaches it from
  std::vector<calibration::Axis> channels;
  int samples = 1;  // readings per channel
  bool dwell = false;
};

struct PlannedAction {
  enum class Kind { home, move, measure, prompt, park };
  Kind kind = Kind::home;
  std::size_t step = 0;
  std::vector<std::string> stages;      // home
  StageTargets targets;                 // move, park
  StageSides approach;                  // move: +1; park: 0 (the shortest way)
  std::optional<std::size_t> position;  // measure
  std::string message;                  // prompt
};

struct Plan {
  std::vector<PlannedAction> actions;
  std::vector<PlannedPosition> positions;
  // The positions of each sweep step, [first, last]: when the last is measured the sweep is
  // complete and goes to the calibration module.
  std::vector<std::pair<std::size_t, std::size_t>> sweeps;
};

// A sequence step that cannot be carried out on this bench: the pointer names the step field.
struct PlanProblem {
  std::string pointer;
  std::string reason;
};
class PlanError : public std::runtime_error {
 public:
  explicit PlanError(std::vector<PlanProblem> problems);
  const std::vector<PlanProblem>& problems() const { return problems_; }

 private:
  std::vector<PlanProblem> problems_;
};

// The sweep stage angle at which `axis` points up, with the index stage at index_deg; nullopt
// when the axis is not in the sweep's vertical plane there.
std::optional<double> sweep_zero_deg(const instruments::BenchConfig& bench, calibration::Axis axis,
                                     double index_deg);

// +1 when turning the sweep stage positively from `zero_deg` moves the tumble angle of `axis`
// towards its pendulous direction (calibration::canonical_pendulous_direction), else -1: the
// stage angle of tumble angle a is zero_deg + direction * a.
int tumble_direction(const instruments::BenchConfig& bench, calibration::Axis axis,
                     double index_deg, double zero_deg);

// Each sweep's positions are visited in one direction without an unwind in the middle: the plan
// picks, of the stage angles equivalent modulo a full turn, the run of them that lies within the
// soft limits (the first one's approach point too) and is nearest to where the stage stands.
// Only a sweep wider than the soft limits turns back, and the position after the turn is then
// approached like the first. A move step that a position follows directly is carried out with
// that position's move (every stage at once, one settle). A park goes by the shortest way to an
// equivalent of its angle within the limits.
Plan make_plan(const sequences::Sequence& sequence, const instruments::BenchConfig& bench);

// The moves that take the stages to `targets`, each stage arriving from its side: a stage that
// would otherwise arrive from the other side (or whose position is unknown: absent from
// from_deg) first goes to its approach point, the target less side x its `approach_deg`, within
// its soft limits. Every leg moves its stages together; the last one ends at the targets.
// Stages whose target equals where they stand and that need no approach are left out.
std::vector<StageTargets> approach_legs(const instruments::BenchConfig& bench,
                                        const StageTargets& targets, const StageSides& sides,
                                        const std::map<std::string, double>& from_deg);

// The trapezoid profile's duration of a move of `distance_deg` (triangular when it never
// reaches the speed), in physical seconds.
double motion_time_s(double distance_deg, double speed_deg_per_s, double acceleration_deg_per_s2);

// The shortest time the bench can carry out the plan in, in real seconds (physical seconds
// times the bench's time_scale): every leg of every move (approach_legs, the stages of a leg
// together) by the trapezoid profile at the sequence's speed and acceleration, plus the drive's
// in-position window (the simulated stage's, 0 for a real bench), one settle after the last
// leg, and at every position the samples of the slowest meter, every meter integrating at once
// (NPLC / mains, twice with autozero on, plus the trigger delay). Homing, prompts and
// instrument round trips are not counted; the stages start at 0.
struct PlanTime {
  double total_s = 0;
  double motion_s = 0;  // legs and in-position windows
  double settle_s = 0;
  double integration_s = 0;
  std::size_t legs = 0;  // approach legs included
  std::size_t approach_legs = 0;
  double travel_deg = 0;  // summed over the stages
  // Per stage, its longest single leg: what bounds one move call (watchdog_check.hpp).
  std::map<std::string, double> longest_leg_deg;
};
PlanTime physical_limit(const Plan& plan, const sequences::Sequence& sequence,
                        const instruments::BenchConfig& bench);

}  // namespace calbench::daemon
