#include "calbench/jsonio/parse.hpp"
#include "calbench/simulator/replay.hpp"

#include <spdlog/spdlog.h>
#include <algorithm>
#include <cmath>
#include <fstream>
#include <nlohmann/json.hpp>
#include <stdexcept>

namespace calbench::simulator {

using nlohmann::json;

Replay::Replay(const std::filesystem::path& run, double tolerance_deg,
               const std::vector<std::string>& meter_names)
    : tolerance_deg_(tolerance_deg) {
  const std::filesystem::path file =
      std::filesystem::is_directory(run) ? run / "journal.jsonl" : run;
  std::ifstream in(file);
  if (!in) throw std::runtime_error("replay: cannot open " + file.string());
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  // (step, position, meter) -> index in that meter's entries
  std::map<std::tuple<long, long, std::string>, std::size_t> where;
  auto entry_for = [&](long step, long position, const std::string& meter) -> Entry& {
    const auto key = std::make_tuple(step, position, meter);
    auto it = where.find(key);
    MeterLog& log = meters_[meter];
    if (it == where.end()) {
      it = where.emplace(key, log.entries.size()).first;
      Entry e;
      e.step = step;
      e.position = position;
      e.sweep_deg = e.index_deg = NAN;
      log.entries.push_back(std::move(e));
    }
    return log.entries[it->second];
  };
  std::size_t readings = 0, faults = 0;
  std::map<std::pair<long, long>, int> failed_attempts, failures_counted;
  for (std::size_t i = 0; i < lines.size(); ++i) {
    const std::string where_text = file.string() + ":" + std::to_string(i + 1);
    if (lines[i].find_first_not_of(" \t\r") == std::string::npos) continue;
    json r;
    try {
      r = jsonio::parse(lines[i]);
    } catch (const json::parse_error&) {
      if (i + 1 == lines.size()) {  // a torn last line: the daemon died while writing it
        spdlog::warn("replay: {}: torn last line dropped", where_text);
        continue;
      }
      throw std::runtime_error("replay: " + where_text + ": not a JSON record");
    }
    const std::string type = r.value("type", "");
    try {
      if (type == "reading") {
        const long step = r.at("step").get<long>();
        const long position = r.at("position").get<long>();
        const double sweep = r.at("sweep_deg").get<double>();
        const double index = r.contains("index_deg") ? r.at("index_deg").get<double>() : 0.0;
        for (const auto& [channel, c] : r.at("channels").items()) {
          const std::string meter = c.at("meter").get<std::string>();
          Entry& e = entry_for(step, position, meter);
          e.sweep_deg = sweep;
          e.index_deg = index;
          for (const json& v : c.at("samples_v")) e.samples_v.push_back(v.get<double>());
          // The daemon journals overload readings (9.9E37) as a count, apart from the values.
          const std::size_t overloads = c.value("overloads", std::size_t{0});
          e.samples_v.insert(e.samples_v.end(), overloads, 9.9e37);
        }
        ++readings;
      } else if (type == "fault") {
        const std::string instrument = r.at("instrument").get<std::string>();
        const long step = r.at("step").get<long>();
        const long position = r.at("position").get<long>();
        const bool meter =
            std::find(meter_names.begin(), meter_names.end(), instrument) != meter_names.end();
        if (!meter) {
          spdlog::warn("replay: {}: fault of {} (not a meter) is not replayed", where_text,
                       instrument);
          continue;
        }
        const int attempt = r.value("attempt", 0);
        failed_attempts[{step, position}] =
            std::max(failed_attempts[{step, position}], attempt > 0 ? attempt : 1);
        ++failures_counted[{step, position}];
        Entry& e = entry_for(step, position, instrument);
        e.faults.emplace_back(attempt, r.value("error", std::string("fault")));
        ++faults;
      }
    } catch (const json::exception& e) {
      throw std::runtime_error("replay: " + where_text + ": " + type + " record: " + e.what());
    }
  }
  // Attempts per position: one fault record per failed attempt, then the successful one.
  for (auto& [meter, log] : meters_)
    for (Entry& e : log.entries) {
      const std::pair<long, long> key{e.step, e.position};
      const int failed = std::max(failed_attempts.count(key) ? failed_attempts.at(key) : 0,
                                  failures_counted.count(key) ? failures_counted.at(key) : 0);
      e.attempts_total = failed + 1;
      int next = 1;  // records without an attempt number take the next free one
      for (auto& [attempt, error] : e.faults)
        if (attempt <= 0)
          attempt = next++;
        else
          next = attempt + 1;
    }
  // Faults at positions never measured have no angles to match on.
  for (auto& [meter, log] : meters_) {
    std::erase_if(log.entries, [&](const Entry& e) {
      if (!std::isnan(e.sweep_deg)) return false;
      spdlog::warn(
          "replay: {} fault(s) of {} at step {} position {} have no recorded reading "
          "there: not replayed",
          e.faults.size(), meter, e.step, e.position);
      return true;
    });
  }
  std::erase_if(meters_, [](const auto& m) { return m.second.entries.empty(); });
  spdlog::info("replay: {} reading and {} fault records from {}", readings, faults, file.string());
}

std::size_t Replay::positions(const std::string& meter) const {
  const auto it = meters_.find(meter);
  return it == meters_.end() ? 0 : it->second.entries.size();
}

std::optional<SampleBatch> Replay::samples(const std::string& meter, std::size_t count,
                                           double sweep_deg, double index_deg) {
  const auto it = meters_.find(meter);
  if (it == meters_.end()) {
    spdlog::error("replay: meter {} has no recorded readings: no reply", meter);
    return std::nullopt;
  }
  MeterLog& log = it->second;
  auto matches = [&](const Entry& e) {
    return std::fabs(e.sweep_deg - sweep_deg) <= tolerance_deg_ &&
           std::fabs(e.index_deg - index_deg) <= tolerance_deg_;
  };
  std::size_t k = log.cursor;
  while (k < log.entries.size() && (log.entries[k].done() || !matches(log.entries[k]))) ++k;
  if (k == log.entries.size()) {
    std::string next = "none left";
    if (log.cursor < log.entries.size()) {
      const Entry& n = log.entries[log.cursor];
      next = "step " + std::to_string(n.step) + " position " + std::to_string(n.position) +
             " at sweep " + std::to_string(n.sweep_deg) + " index " + std::to_string(n.index_deg);
    }
    spdlog::error(
        "replay: {} asked for {} samples at sweep {} deg, index {} deg: no recorded "
        "position there (next recorded: {}): no reply",
        meter, count, sweep_deg, index_deg, next);
    return std::nullopt;
  }
  for (std::size_t s = log.cursor; s < k; ++s)
    if (!log.entries[s].done())
      spdlog::warn("replay: {}: recorded step {} position {} skipped", meter, log.entries[s].step,
                   log.entries[s].position);
  log.cursor = k;
  Entry& e = log.entries[k];
  for (const auto& [attempt, error] : e.faults) {
    if (attempt != e.attempt || e.used != 0) continue;
    spdlog::warn("replay: {}: step {} position {}: recorded fault \"{}\" (attempt {}): no reply",
                 meter, e.step, e.position, error, attempt);
    ++e.attempt;
    if (e.done()) ++log.cursor;
    return std::nullopt;
  }
  if (e.used + count > e.samples_v.size()) {
    spdlog::error(
        "replay: {}: step {} position {}: asked for {} samples, {} recorded remain: "
        "no reply",
        meter, e.step, e.position, count, e.samples_v.size() - e.used);
    return std::nullopt;
  }
  SampleBatch batch;
  batch.recorded = true;
  batch.values_v.assign(e.samples_v.begin() + static_cast<long>(e.used),
                        e.samples_v.begin() + static_cast<long>(e.used + count));
  e.used += count;
  if (e.used == e.samples_v.size()) {  // this attempt is complete
    e.used = 0;
    ++e.attempt;
    if (e.done()) ++log.cursor;
  }
  return batch;
}

}  // namespace calbench::simulator
