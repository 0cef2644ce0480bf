#include "calbench/simulator/faults.hpp"
#include "calbench/jsonio/parse.hpp"

#include <spdlog/spdlog.h>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <stdexcept>

namespace calbench::simulator {
namespace {

using nlohmann::json;

const std::vector<std::pair<const char*, FaultKind>>& kind_names() {
  static const std::vector<std::pair<const char*, FaultKind>> names{
      {"drop", FaultKind::drop},           {"delay", FaultKind::delay},
      {"garbage", FaultKind::garbage},     {"truncate", FaultKind::truncate},
      {"silence", FaultKind::silence},     {"overload", FaultKind::overload},
      {"exception", FaultKind::exception}, {"stall", FaultKind::stall},
      {"alarm", FaultKind::alarm},         {"sensor_failure", FaultKind::sensor_failure}};
  return names;
}

std::string kind_name(FaultKind k) {
  for (const auto& [n, kind] : kind_names())
    if (kind == k) return n;
  return "?";
}

[[noreturn]] void bad(const std::string& key, const std::string& why) {
  throw std::invalid_argument("fault: " + key + ": " + why);
}

double number(const json& j, const std::string& key) {
  if (!j.is_number()) bad(key, "must be a number");
  return j.get<double>();
}

}  // namespace

FaultSpec fault_from_json(const json& j) {
  if (!j.is_object()) bad("/", "must be an object");
  FaultSpec f;
  for (const auto& [key, value] : j.items()) {
    if (key == "id") {
      if (!value.is_string()) bad(key, "must be a string");
      f.id = value.get<std::string>();
    } else if (key == "target") {
      if (!value.is_string()) bad(key, "must be an instrument name");
      f.target = value.get<std::string>();
    } else if (key == "kind") {
      const std::string k = value.is_string() ? value.get<std::string>() : "";
      bool found = false;
      for (const auto& [n, kind] : kind_names())
        if (k == n) {
          f.kind = kind;
          found = true;
        }
      if (!found)
        bad(key, "\"" + k +
                     "\" is not drop, delay, garbage, truncate, silence, overload, exception, "
                     "stall, alarm or sensor_failure");
    } else if (key == "delay_s") {
      f.delay_s = number(value, key);
      if (f.delay_s < 0) bad(key, "must be >= 0");
    } else if (key == "code") {
      if (!value.is_number_integer()) bad(key, "must be an integer");
      f.code = value.get<int>();
    } else if (key == "count") {
      if (!value.is_number_unsigned()) bad(key, "must be an unsigned integer (0: unlimited)");
      f.count = value.get<std::uint64_t>();
    } else if (key == "when") {
      if (!value.is_object()) bad(key, "must be an object");
      for (const auto& [ck, cv] : value.items()) {
        const std::string k = "when/" + ck;
        if (ck == "after_requests") {
          if (!cv.is_number_unsigned()) bad(k, "must be an unsigned integer");
          f.when.after_requests = cv.get<std::uint64_t>();
        } else if (ck == "at_time_s") {
          f.when.at_time_s = number(cv, k);
        } else if (ck == "stage") {
          if (!cv.is_string()) bad(k, "must be a stage name");
          f.when.stage = cv.get<std::string>();
        } else if (ck == "at_deg") {
          f.when.at_deg = number(cv, k);
        } else if (ck == "tolerance_deg") {
          f.when.tolerance_deg = number(cv, k);
          if (!(f.when.tolerance_deg > 0)) bad(k, "must be > 0");
        } else {
          bad(k, "unknown key");
        }
      }
    } else {
      bad(key, "unknown key");
    }
  }
  if (f.target.empty()) bad("target", "missing");
  return f;
}

std::vector<FaultSpec> faults_from_file(const std::string& path) {
  std::ifstream in(path);
  if (!in) throw std::invalid_argument(path + ": cannot open the faults file");
  std::stringstream text;
  text << in.rdbuf();
  json doc;
  try {
    doc = jsonio::parse(text.str());
  } catch (const json::parse_error& e) {
    throw std::invalid_argument(path + ": not valid JSON: " + e.what());
  }
  const json& list = doc.is_object() && doc.contains("faults") ? doc.at("faults") : doc;
  if (!list.is_array()) throw std::invalid_argument(path + ": expected {\"faults\": [...]}");
  std::vector<FaultSpec> out;
  for (std::size_t i = 0; i < list.size(); ++i) {
    try {
      out.push_back(fault_from_json(list[i]));
    } catch (const std::invalid_argument& e) {
      throw std::invalid_argument(path + ": /faults/" + std::to_string(i) + ": " + e.what());
    }
  }
  return out;
}

std::string FaultEngine::add(FaultSpec spec, double now_s) {
  SimBench::SimStage* stage = bench_.find_stage(spec.target);
  SimBench::SimMeter* meter = bench_.find_meter(spec.target);
  SimBench::SimEnvironment* environment = bench_.find_environment(spec.target);
  if (!stage && !meter && !environment)
    bad("target",
        "\"" + spec.target + "\" is no stage or meter of the bench (nor its environment sensor)");
  if (environment && (spec.kind == FaultKind::overload || spec.kind == FaultKind::stall ||
                      spec.kind == FaultKind::alarm))
    bad("kind", kind_name(spec.kind) + " does not apply to the environment sensor " + spec.target);
  if (!environment && spec.kind == FaultKind::sensor_failure)
    bad("kind", "sensor_failure applies to the environment sensor, not to " + spec.target);
  if (meter && (spec.kind == FaultKind::exception || spec.kind == FaultKind::stall ||
                spec.kind == FaultKind::alarm))
    bad("kind", kind_name(spec.kind) + " applies to stages, not to meter " + spec.target);
  if (stage && spec.kind == FaultKind::overload)
    bad("kind", "overload applies to meters, not to stage " + spec.target);
  if (spec.when.at_deg && !spec.when.stage) {
    if (stage)
      spec.when.stage = spec.target;
    else
      bad("when/stage", "at_deg needs the stage it refers to");
  }
  if (spec.when.stage && !bench_.find_stage(*spec.when.stage))
    bad("when/stage", "\"" + *spec.when.stage + "\" is no stage of the bench");
  if (spec.id.empty()) spec.id = "f" + std::to_string(next_id_++);
  Active a{spec, 0, false};
  if (stage && (spec.kind == FaultKind::stall || spec.kind == FaultKind::alarm)) {
    if (spec.when.stage && *spec.when.stage != spec.target)
      bad("when/stage", "a stall or alarm fires where its own stage is");
    if (spec.when.at_deg || spec.when.at_time_s) {
      const StageAlarm alarm = spec.kind == FaultKind::alarm
                                   ? static_cast<StageAlarm>(spec.code ? spec.code : 2)
                                   : StageAlarm::none;
      stage->model.arm_freeze(spec.when.at_deg, spec.when.at_time_s, alarm);
      a.armed_on_stage = true;
    }
  }
  if (environment && spec.kind == FaultKind::sensor_failure) {
    environment->model.set_failed(true);  // from now until cleared
    a.armed_on_stage = true;              // not a request fault
  }
  spdlog::info("fault {} armed: {} on {}", spec.id, kind_name(spec.kind), spec.target);
  (void)now_s;
  faults_.push_back(std::move(a));
  return spec.id;
}

void FaultEngine::clear() {
  faults_.clear();
  for (auto& s : bench_.stages()) s.model.disarm_freeze();
  if (SimBench::SimEnvironment* e = bench_.environment()) e->model.set_failed(false);
}

std::uint64_t FaultEngine::requests(const std::string& target) const {
  for (const auto& [t, n] : request_counts_)
    if (t == target) return n;
  return 0;
}

bool FaultEngine::holds(const FaultCondition& c, const std::string& /*target*/,
                        std::uint64_t request_number, double now_s) const {
  if (c.after_requests && request_number <= *c.after_requests) return false;
  if (c.at_time_s && now_s < *c.at_time_s) return false;
  if (c.at_deg) {
    SimBench::SimStage* s = bench_.find_stage(*c.stage);
    if (!s || std::fabs(s->model.position_deg(now_s) - *c.at_deg) > c.tolerance_deg) return false;
  }
  return true;
}

namespace {

// The kinds of fault that shape the reply by one flag of the action.
bool FaultAction::*flag_of(FaultKind kind) {
  static constexpr std::pair<FaultKind, bool FaultAction::*> flags[] = {
      {FaultKind::drop, &FaultAction::drop},         {FaultKind::garbage, &FaultAction::garbage},
      {FaultKind::truncate, &FaultAction::truncate}, {FaultKind::silence, &FaultAction::silence},
      {FaultKind::overload, &FaultAction::overload},
  };
  for (const auto& [k, flag] : flags)
    if (k == kind) return flag;
  return nullptr;
}

}  // namespace

FaultAction FaultEngine::on_request(const std::string& target, double now_s) {
  std::uint64_t* counter = nullptr;
  for (auto& [t, n] : request_counts_)
    if (t == target) counter = &n;
  if (!counter) counter = &request_counts_.emplace_back(target, 0).second;
  const std::uint64_t number = ++*counter;

  FaultAction action;
  for (Active& a : faults_) {
    if (a.spec.target != target || a.armed_on_stage) continue;
    if (a.spec.count != 0 && a.fired >= a.spec.count) continue;
    if (!holds(a.spec.when, target, number, now_s)) continue;
    ++a.fired;
    action.fired.push_back(a.spec.id);
    spdlog::warn("fault {} fires: {} on {} (request {})", a.spec.id, kind_name(a.spec.kind), target,
                 number);
    if (bool FaultAction::*flag = flag_of(a.spec.kind)) {
      action.*flag = true;
      continue;
    }
    switch (a.spec.kind) {
      case FaultKind::drop:
      case FaultKind::garbage:
      case FaultKind::truncate:
      case FaultKind::silence:
      case FaultKind::overload:
        break;  // flag_of's
      case FaultKind::delay:
        action.delay_s += a.spec.delay_s;
        break;
      case FaultKind::exception:
        action.exception_code = a.spec.code ? a.spec.code : 4;
        break;
      case FaultKind::sensor_failure:
        break;  // armed at add(): the sensor's state, not a request's
      case FaultKind::stall:
      case FaultKind::alarm: {
        SimBench::SimStage* s = bench_.find_stage(target);
        const StageAlarm alarm = a.spec.kind == FaultKind::alarm
                                     ? static_cast<StageAlarm>(a.spec.code ? a.spec.code : 2)
                                     : StageAlarm::none;
        if (alarm != StageAlarm::none)
          s->model.raise_alarm(now_s, alarm);  // the drive stops with the alarm now
        else
          s->model.arm_freeze(std::nullopt, now_s);  // this motion, or the next, freezes now
        break;
      }
    }
  }
  return action;
}

json FaultEngine::to_json() const {
  json list = json::array();
  for (const Active& a : faults_) {
    json w = json::object();
    if (a.spec.when.after_requests) w["after_requests"] = *a.spec.when.after_requests;
    if (a.spec.when.at_time_s) w["at_time_s"] = *a.spec.when.at_time_s;
    if (a.spec.when.stage) w["stage"] = *a.spec.when.stage;
    if (a.spec.when.at_deg) {
      w["at_deg"] = *a.spec.when.at_deg;
      w["tolerance_deg"] = a.spec.when.tolerance_deg;
    }
    json f{{"id", a.spec.id},
           {"target", a.spec.target},
           {"kind", kind_name(a.spec.kind)},
           {"count", a.spec.count},
           {"when", w},
           {"fired", a.fired}};
    if (a.spec.kind == FaultKind::delay) f["delay_s"] = a.spec.delay_s;
    if (a.spec.code) f["code"] = a.spec.code;
    if (a.spec.kind == FaultKind::sensor_failure) {
      f["armed_on_stage"] = true;
      f["pending"] = false;
      f["fired"] = 1;
    } else if (a.armed_on_stage) {
      const SimBench::SimStage* s = bench_.find_stage(a.spec.target);
      f["armed_on_stage"] = true;
      f["pending"] = s->model.freeze_armed();
      // The drive consumed the freeze: it struck once (the count is for request faults).
      if (!s->model.freeze_armed()) f["fired"] = 1;
    }
    list.push_back(std::move(f));
  }
  return list;
}

}  // namespace calbench::simulator
