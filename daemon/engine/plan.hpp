// A sequence expanded into what the engine does, in order, on this bench: every stage target
// computed from the kinematics, every measurement position numbered. Pure: no I/O.
#pragma once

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

struct PlannedPosition {
  std::size_t index = 0;                  // 0-based over the whole run: the journal's "position"
  std::size_t step = 0;                   // index of the sequence step it belongs to
  std::optional<calibration::Axis> axis;  // the axis under test (sweeps), none for a dwell
  std::optional<double> angle_deg;        // tumble angle of that axis: 0 = pointing up
  StageTargets stage_deg;                 // where every stage stands for this position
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

Plan make_plan(const sequences::Sequence& sequence, const instruments::BenchConfig& bench);

}  // namespace calbench::daemon
