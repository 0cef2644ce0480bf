#include "plan.hpp"

#include <algorithm>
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


bool within(const instruments::StageConfig& stage, double deg) {
  return deg >= stage.soft_limits_deg[0] - 1e-9 && deg <= stage.soft_limits_deg[1] + 1e-9;
}

// A target and the point it is approached from (side: +1 from below, -1 from above) both
// within the soft limits.
bool reachable(const instruments::StageConfig& stage, double deg, int side) {
  return within(stage, deg) && within(stage, deg - side * stage.approach_deg);
}

// What it costs to go from `from` to `to` arriving from `side`, in degrees travelled: the
// plan's measure for choosing between equivalent stage angles.
double travel_deg(double from, double to, int side, double approach_deg) {
  if (approach_deg <= 0 || side * (to - from) > 0) return std::fabs(to - from);
  return std::fabs(from - (to - side * approach_deg)) + approach_deg;
}

// The stage angles of a sweep, from its raw angles (a linear run in the direction `side`):
// one shift by whole turns for the whole run when one fits within the soft limits (the
// nearest to `from` of those that do), so that the sweep never turns back. Otherwise each
// position keeps the previous shift while it fits and else turns back to the lowest-lying
// equivalent (for side -1 the highest), which the engine approaches like a first position.
// nullopt for a position with no equivalent within the limits.
std::vector<std::optional<double>> sweep_stage_angles(const instruments::StageConfig& stage,
                                                      const std::vector<double>& raw, int side,
                                                      double from) {
  std::vector<std::optional<double>> out(raw.size());
  if (raw.empty()) return out;
  const double lo = stage.soft_limits_deg[0], hi = stage.soft_limits_deg[1];
  // Whole turns that can bring raw[0] within the limits.
  const int k_lo = int(std::floor((lo - raw[0]) / 360.0)) - 1;
  const int k_hi = int(std::ceil((hi - raw[0]) / 360.0)) + 1;
  std::optional<int> best;
  double best_cost = 0;
  for (int k = k_lo; k <= k_hi; ++k) {
    const double shift = 360.0 * k;
    if (!reachable(stage, raw.front() + shift, side)) continue;
    bool fits = true;
    for (double r : raw) fits = fits && within(stage, r + shift);
    if (!fits) continue;
    const double cost = travel_deg(from, raw.front() + shift, side, stage.approach_deg);
    if (!best || cost < best_cost - 1e-9) {
      best = k;
      best_cost = cost;
    }
  }
  if (best) {
    for (std::size_t i = 0; i < raw.size(); ++i) out[i] = raw[i] + 360.0 * *best;
    return out;
  }
  // Wider than the limits: the fewest turns back, each to the far end of the range.
  const auto far_end = [&](double r) -> std::optional<double> {
    std::optional<double> pick;
    for (int k = int(std::floor((lo - r) / 360.0)) - 1; k <= int(std::ceil((hi - r) / 360.0)) + 1;
         ++k) {
      const double d = r + 360.0 * k;
      if (reachable(stage, d, side) && (!pick || side * (d - *pick) < 0)) pick = d;
    }
    return pick;
  };
  std::optional<double> shift;
  for (std::size_t i = 0; i < raw.size(); ++i) {
    if (!shift || !within(stage, raw[i] + *shift)) {
      const auto d = far_end(raw[i]);
      if (!d) return out;  // out[i] stays nullopt: the caller names the position
      shift = *d - raw[i];
    }
    out[i] = raw[i] + *shift;
  }
  return out;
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
  // The side each stage last reached its target from, as the plan has it: the index stage
  // always from below, the sweep stage in its sweep's direction (a dwell keeps them).
  std::map<std::string, int> sides;
  for (const auto& stage : bench.stages) sides[stage.name] = +1;
  const auto sides_now = [&] {
    StageSides t;
    for (const auto& stage : bench.stages) t.emplace_back(stage.name, sides[stage.name]);
    return t;
  };

  for (std::size_t s = 0; s < sequence.steps.size(); ++s) {
    const std::string pointer = "/steps/" + std::to_string(s);
    std::visit(
        [&](const auto& step) {
          using T = std::decay_t<decltype(step)>;
          if constexpr (std::is_same_v<T, sequences::HomeStep>) {
            PlannedAction a{PlannedAction::Kind::home, s, step.stages, {}, {}, std::nullopt, {}};
            for (const auto& name : step.stages) where[name] = 0.0;
            plan.actions.push_back(a);
          } else if constexpr (std::is_same_v<T, sequences::MoveStep>) {
            where[step.stage] = step.position_deg;
            sides[step.stage] = +1;
            plan.actions.push_back({PlannedAction::Kind::move,
                                    s,
                                    {},
                                    {{step.stage, step.position_deg}},
                                    {{step.stage, +1}},
                                    std::nullopt,
                                    {}});
          } else if constexpr (std::is_same_v<T, sequences::ParkStep>) {
            // The shortest way: the equivalent of the angle within the limits nearest to where
            // the stage stands (a rotary stage parked at 360 deg is parked at 0).
            StageTargets targets;
            StageSides either;
            for (const auto& [name, deg] : step.positions_deg) {
              const instruments::StageConfig* stage = bench.find_stage(name);
              const double at = where.count(name) ? where[name] : 0.0;
              const double target = stage ? within_limits(*stage, deg, at).value_or(deg) : deg;
              where[name] = target;
              targets.emplace_back(name, target);
              either.emplace_back(name, 0);
            }
            plan.actions.push_back(
                {PlannedAction::Kind::park, s, {}, targets, either, std::nullopt, {}});
          } else if constexpr (std::is_same_v<T, sequences::PromptStep>) {
            plan.actions.push_back(
                {PlannedAction::Kind::prompt, s, {}, {}, {}, std::nullopt, step.message});
          } else if constexpr (std::is_same_v<T, sequences::DwellStep>) {
            PlannedPosition p;
            p.index = plan.positions.size();
            p.step = s;
            p.stage_deg = targets_now();
            p.approach = sides_now();
            p.channels = step.channels;
            p.samples = step.readings;
            p.dwell = true;
            plan.actions.push_back({PlannedAction::Kind::measure, s, {}, {}, {}, p.index, {}});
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
            std::vector<double> raw;
            for (int k = 0; k < step.count; ++k) raw.push_back(*zero + turn * step.angle_deg(k));
            // The stage's direction: that of the tumble angle through the kinematics (a sweep
            // of one position has none of its own: the sequence's direction says it).
            const int side = turn * step.direction * (step.step_deg < 0 ? -1 : 1);
            const auto stage_deg = sweep_stage_angles(*stage, raw, side, where[stage->name]);
            if (const auto outside = std::find_if(stage_deg.begin(), stage_deg.end(),
                                                  [](const auto& d) { return !d; });
                outside != stage_deg.end()) {
              const int k = int(outside - stage_deg.begin());
              problems.push_back({pointer, "position " + std::to_string(k) + " (tumble angle " +
                                               std::to_string(step.angle_deg(k)) + " deg, stage " +
                                               std::to_string(raw[std::size_t(k)]) +
                                               " deg) is outside the soft limits of stage \"" +
                                               stage->name + "\""});
              return;
            }
            sides[stage->name] = side;
            const std::size_t first = plan.positions.size();
            for (int k = 0; k < step.count; ++k) {
              const double angle = step.angle_deg(k);
              where[stage->name] = *stage_deg[std::size_t(k)];
              PlannedPosition p;
              p.index = plan.positions.size();
              p.step = s;
              p.axis = step.axis;
              p.angle_deg = std::fmod(std::fmod(angle, 360.0) + 360.0, 360.0);
              p.stage_deg = targets_now();
              p.approach = sides_now();
              p.channels = step.channels;
              p.samples = sequence.meter.samples_per_position;
              plan.actions.push_back({PlannedAction::Kind::measure, s, {}, {}, {}, p.index, {}});
              plan.positions.push_back(p);
            }
            plan.sweeps.emplace_back(first, plan.positions.size() - 1);
          }
        },
        sequence.steps[s]);
  }
  if (!problems.empty()) throw PlanError(problems);
  // A move step right before a position: that position's move carries its target (every
  // position holds every stage's), so the stages go together and settle once.
  std::vector<PlannedAction> actions;
  actions.reserve(plan.actions.size());
  for (std::size_t i = 0; i < plan.actions.size(); ++i) {
    const bool folded = plan.actions[i].kind == PlannedAction::Kind::move &&
                        i + 1 < plan.actions.size() &&
                        plan.actions[i + 1].kind == PlannedAction::Kind::measure;
    if (!folded) actions.push_back(std::move(plan.actions[i]));
  }
  // Both live as long as the run: no capacity beyond their size (a quarter of a 3240-position
  // plan's bytes were slack).
  actions.shrink_to_fit();
  plan.actions = std::move(actions);
  plan.positions.shrink_to_fit();
  return plan;
}

std::vector<StageTargets> approach_legs(const instruments::BenchConfig& bench,
                                        const StageTargets& targets, const StageSides& sides,
                                        const std::map<std::string, double>& from_deg) {
  StageTargets first, last;
  for (const auto& [name, deg] : targets) {
    const instruments::StageConfig* stage = bench.find_stage(name);
    int side = 0;
    for (const auto& [n, sd] : sides)
      if (n == name) side = sd;
    const double approach = stage ? stage->approach_deg : 0.0;
    const auto from = from_deg.find(name);
    // From the other side, from the target itself (which side it came from is not known
    // here), or from an unknown position (after homing or a recovery): approach.
    const bool turn = side != 0 && approach > 0 &&
                      (from == from_deg.end() || side * (deg - from->second) <= 1e-9);
    double point = deg - side * approach;
    if (stage) point = std::clamp(point, stage->soft_limits_deg[0], stage->soft_limits_deg[1]);
    if (turn && std::fabs(point - deg) > 1e-9) {
      first.emplace_back(name, point);
      last.emplace_back(name, deg);
    } else {
      first.emplace_back(name, deg);  // straight there, while the others approach
    }
  }
  std::vector<StageTargets> legs;
  if (!first.empty()) legs.push_back(std::move(first));
  if (!last.empty()) legs.push_back(std::move(last));
  return legs;
}

double motion_time_s(double distance_deg, double speed_deg_per_s,
                     double acceleration_deg_per_s2) {
  const double d = std::fabs(distance_deg), v = speed_deg_per_s, a = acceleration_deg_per_s2;
  if (!(d > 0) || !(v > 0) || !(a > 0)) return 0.0;
  return d >= v * v / a ? d / v + v / a : 2.0 * std::sqrt(d / a);
}

PlanTime physical_limit(const Plan& plan, const sequences::Sequence& sequence,
                        const instruments::BenchConfig& bench) {
  PlanTime t;
  std::map<std::string, double> at, commanded;  // as the engine keeps them
  for (const auto& stage : bench.stages) at[stage.name] = 0.0;
  const auto in_position_s = [&](const std::string& name) {
    return bench.simulation ? bench.simulation->stage_options(name).in_position_settle_s : 0.0;
  };
  const auto move = [&](const StageTargets& targets, const StageSides& sides) {
    // The engine moves a stage unless it was last commanded to this very target.
    StageTargets todo;
    for (const auto& [name, deg] : targets) {
      const auto c = commanded.find(name);
      if (c == commanded.end() || std::fabs(c->second - deg) > 1e-9) todo.emplace_back(name, deg);
    }
    if (todo.empty()) return;
    double settle = 0;
    const auto legs = approach_legs(bench, todo, sides, at);
    for (std::size_t i = 0; i < legs.size(); ++i) {
      double leg_s = 0;
      for (const auto& [name, deg] : legs[i]) {
        const instruments::StageConfig* stage = bench.find_stage(name);
        if (!stage) continue;
        const double d = std::fabs(deg - at[name]);
        const double v = sequence.motion.speed_deg_per_s.value_or(stage->speed_deg_per_s);
        const double a =
            sequence.motion.acceleration_deg_per_s2.value_or(stage->acceleration_deg_per_s2);
        leg_s = std::max(leg_s, motion_time_s(d, v, a) + in_position_s(name));
        settle = std::max(settle, sequence.motion.settle_s.value_or(stage->settle_s));
        t.travel_deg += d;
        t.longest_leg_deg[name] = std::max(t.longest_leg_deg[name], d);
        at[name] = deg;
      }
      t.motion_s += leg_s;
      ++t.legs;
      if (i + 1 < legs.size()) ++t.approach_legs;
    }
    for (const auto& [name, deg] : todo) commanded[name] = deg;
    t.settle_s += settle;
  };
  // A sample: the trigger delay (automatic: 1.5 ms at NPLC >= 1, 1 ms below; 34401A User's
  // Guide) and the aperture, twice with autozero on (a zero reading after each).
  const sequences::MeterSettings& m = sequence.meter;
  const double delay_s = m.trigger_delay_s.value_or(m.nplc >= 1 ? 0.0015 : 0.001);
  const double sample_s = delay_s + m.nplc / bench.mains_frequency_hz *
                                        (m.autozero == sequences::Autozero::on ? 2.0 : 1.0);
  for (const PlannedAction& a : plan.actions) {
    switch (a.kind) {
      case PlannedAction::Kind::home:
        for (const std::string& name : a.stages) {
          t.travel_deg += std::fabs(at[name]);
          at[name] = 0.0;  // as the engine has it after homing
          commanded.erase(name);
        }
        break;
      case PlannedAction::Kind::move:
      case PlannedAction::Kind::park:
        move(a.targets, a.approach);
        break;
      case PlannedAction::Kind::measure: {
        const PlannedPosition& p = plan.positions[*a.position];
        move(p.stage_deg, p.approach);
        t.integration_s += p.samples * sample_s;
        break;
      }
      case PlannedAction::Kind::prompt:
        break;
    }
  }
  const double scale = bench.time_scale.value_or(1.0);
  t.motion_s *= scale;
  t.settle_s *= scale;
  t.integration_s *= scale;
  t.total_s = t.motion_s + t.settle_s + t.integration_s;
  return t;
}
}  // namespace calbench::daemon
