#include "plan.hpp"

#include <cmath>
#include <map>
#include <variant>

#include "calbench/calibration/kinematics.hpp"
#include "calbench/instruments/bench_config.hpp"
#include "calbench/sequences/sequence.hpp"

namespace calbench::daemon {

namespace {

std::string joined(const std::vector<PlanProblem>& problems) {
  std::string s = "the sequence cannot run on this bench:";
  for (const PlanProblem& p : problems) s += " " + p.pointer + ": " + p.reason + ";";
  return s;
}

// The equivalent of `deg` (modulo a full turn) inside the soft limits that is nearest to `near`.
std::optional<double> within_limits(const instruments::StageConfig& stage, double deg,
                                    double near) {
  const double lo = stage.soft_limits_deg[0], hi = stage.soft_limits_deg[1];
  std::optional<double> best;
  const double base = deg - 360.0 * std::round((deg - near) / 360.0);
  for (int k = -3; k <= 3; ++k) {
    const double candidate = base + 360.0 * k;
    if (candidate < lo - 1e-9 || candidate > hi + 1e-9) continue;
    if (!best || std::fabs(candidate - near) < std::fabs(*best - near)) best = candidate;
  }
  return best;
}

}  // namespace

PlanError::PlanError(std::vector<PlanProblem> problems)
    : std::runtime_error(joined(problems)), problems_(std::move(problems)) {}

std::optional<double> sweep_zero_deg(const instruments::BenchConfig& bench, calibration::Axis axis,
                                     double index_deg) {
  // In the sweep plane the axis's component of f is cos(sweep - zero): two samples give zero.
  const int i = calibration::index_of(axis);
  const double at_0 = bench.specific_force_g(0.0, index_deg)[i];
  const double at_90 = bench.specific_force_g(90.0, index_deg)[i];
  if (std::fabs(std::hypot(at_0, at_90) - 1.0) > 1e-6) return std::nullopt;
  return std::atan2(at_90, at_0) * 180.0 / 3.14159265358979323846;
}

int tumble_direction(const instruments::BenchConfig& bench, calibration::Axis axis,
                     double index_deg, double zero_deg) {
  // The force across the input axis a little past the zero shows where the stage turning
  // positively swings gravity; the angle must grow towards the canonical pendulous direction.
  const int i = calibration::index_of(axis);
  calibration::Vector3 across = bench.specific_force_g(zero_deg + 10.0, index_deg);
  across[std::size_t(i)] = 0;
  const calibration::Vector3 d = calibration::canonical_pendulous_direction(axis, across);
  const double along = across[0] * d[0] + across[1] * d[1] + across[2] * d[2];
  return along > 0 ? 1 : -1;
}

Plan make_plan(const sequences::Sequence& sequence, const instruments::BenchConfig& bench) {
  Plan plan;
  std::vector<PlanProblem> problems;
  std::map<std::string, double> where;  // the plan's idea of every stage's position
  for (const auto& stage : bench.stages) where[stage.name] = 0.0;
  const auto targets_now = [&] {
    StageTargets t;
    for (const auto& stage : bench.stages) t.emplace_back(stage.name, where[stage.name]);
    return t;
  };
  const auto index_name = bench.index_stage() ? bench.index_stage()->name : std::string();

  for (std::size_t s = 0; s < sequence.steps.size(); ++s) {
    const std::string pointer = "/steps/" + std::to_string(s);
    std::visit(
        [&](const auto& step) {
          using T = std::decay_t<decltype(step)>;
          if constexpr (std::is_same_v<T, sequences::HomeStep>) {
            PlannedAction a{PlannedAction::Kind::home, s, step.stages, {}, std::nullopt, {}};
            for (const auto& name : step.stages) where[name] = 0.0;
            plan.actions.push_back(a);
          } else if constexpr (std::is_same_v<T, sequences::MoveStep>) {
            where[step.stage] = step.position_deg;
            plan.actions.push_back({PlannedAction::Kind::move,
                                    s,
                                    {},
                                    {{step.stage, step.position_deg}},
                                    std::nullopt,
                                    {}});
          } else if constexpr (std::is_same_v<T, sequences::ParkStep>) {
            for (const auto& [name, deg] : step.positions_deg) where[name] = deg;
            plan.actions.push_back(
                {PlannedAction::Kind::park, s, {}, step.positions_deg, std::nullopt, {}});
          } else if constexpr (std::is_same_v<T, sequences::PromptStep>) {
            plan.actions.push_back(
                {PlannedAction::Kind::prompt, s, {}, {}, std::nullopt, step.message});
          } else if constexpr (std::is_same_v<T, sequences::DwellStep>) {
            PlannedPosition p;
            p.index = plan.positions.size();
            p.step = s;
            p.stage_deg = targets_now();
            p.channels = step.channels;
            p.samples = step.readings;
            p.dwell = true;
            plan.actions.push_back({PlannedAction::Kind::measure, s, {}, {}, p.index, {}});
            plan.positions.push_back(p);
          } else if constexpr (std::is_same_v<T, sequences::SweepStep>) {
            const instruments::StageConfig* stage = bench.find_stage(step.stage);
            if (!stage) {
              problems.push_back(
                  {pointer + "/stage", "no stage \"" + step.stage + "\" on the bench"});
              return;
            }
            if (stage != &bench.sweep_stage()) {
              problems.push_back({pointer + "/stage", "\"" + step.stage +
                                                          "\" is not the sweep stage (\"" +
                                                          bench.sweep_stage().name + "\")"});
              return;
            }
            const double index_deg = index_name.empty() ? 0.0 : where[index_name];
            const auto zero = sweep_zero_deg(bench, step.axis, index_deg);
            if (!zero) {
              problems.push_back(
                  {pointer + "/axis",
                   std::string("axis ") + calibration::name_of(step.axis) +
                       " is not in the sweep's vertical plane with the index stage at " +
                       std::to_string(index_deg) + " deg: move the index stage first"});
              return;
            }
            const int turn = tumble_direction(bench, step.axis, index_deg, *zero);
            const std::size_t first = plan.positions.size();
            double near = where[stage->name];
            for (int k = 0; k < step.count; ++k) {
              const double angle = step.angle_deg(k);
              const double raw = *zero + turn * angle;
              const auto target = within_limits(*stage, raw, near);
              if (!target) {
                problems.push_back({pointer, "position " + std::to_string(k) + " (tumble angle " +
                                                 std::to_string(angle) + " deg, stage " +
                                                 std::to_string(raw) +
                                                 " deg) is outside the soft limits of stage \"" +
                                                 stage->name + "\""});
                return;
              }
              near = *target;
              where[stage->name] = *target;
              PlannedPosition p;
              p.index = plan.positions.size();
              p.step = s;
              p.axis = step.axis;
              p.angle_deg = std::fmod(std::fmod(angle, 360.0) + 360.0, 360.0);
              p.stage_deg = targets_now();
              p.channels = step.channels;
              p.samples = sequence.meter.samples_per_position;
              plan.actions.push_back({PlannedAction::Kind::measure, s, {}, {}, p.index, {}});
              plan.positions.push_back(p);
            }
            plan.sweeps.emplace_back(first, plan.positions.size() - 1);
          }
        },
        sequence.steps[s]);
  }
  if (!problems.empty()) throw PlanError(problems);
  return plan;
}

}  // namespace calbench::daemon
