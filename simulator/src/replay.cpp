#include "calbench/simulator/replay.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cmath>
#include <stdexcept>

#include "calbench/records/journal.hpp"

namespace calbench::simulator {

Replay::Replay(const std::filesystem::path& run, double tolerance_deg,
               const std::vector<std::string>& meter_names)
    : tolerance_deg_(tolerance_deg) {
  const std::filesystem::path file =
      std::filesystem::is_directory(run) ? run / "journal.jsonl" : run;
  records::JournalReader reader(file);
  if (!reader.exists()) throw std::runtime_error("replay: cannot open " + file.string());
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
  for (;;) {
    std::optional<records::Record> record;
    try {
      record = reader.next();
    } catch (const records::JournalError& e) {
      throw std::runtime_error(std::string("replay: ") + e.what());
    }
    if (!record) break;
    const std::string where_text = file.string() + ":" + std::to_string(reader.line());
    if (const auto* r = record->get<records::Reading>()) {
      const long step = long(r->step);
      const long position = long(r->position);
      // The stages are commanded to the recorded commanded angles: that is what to match on.
      // Served back per meter: a reference channel (ref_x..) has a meter of its own.
      std::vector<const records::ChannelSamples*> read;
      for (const auto* group : {&r->channels, &r->reference_channels})
        for (const auto& channel : *group)
          if (channel) read.push_back(&*channel);
      for (const records::ChannelSamples* channel : read) {
        Entry& e = entry_for(step, position, channel->meter);
        e.sweep_deg = r->commanded_deg.sweep_deg;
        e.index_deg = r->commanded_deg.index_deg;
        e.samples_v.insert(e.samples_v.end(), channel->samples_v.begin(), channel->samples_v.end());
        // The daemon journals overload readings (9.9E37) as a count, apart from the values.
        e.samples_v.insert(e.samples_v.end(), channel->overloads, 9.9e37);
      }
      ++readings;
    } else if (const auto* f = record->get<records::Fault>()) {
      if (!f->step || !f->position)
        throw std::runtime_error("replay: " + where_text +
                                 ": fault record: /step and /position are needed");
      const long step = long(*f->step);
      const long position = long(*f->position);
      const bool meter =
          std::find(meter_names.begin(), meter_names.end(), f->instrument) != meter_names.end();
      if (!meter) {
        spdlog::warn("replay: {}: fault of {} (not a meter) is not replayed", where_text,
                     f->instrument);
        continue;
      }
      const int attempt = f->attempt;
      failed_attempts[{step, position}] =
          std::max(failed_attempts[{step, position}], attempt > 0 ? attempt : 1);
      ++failures_counted[{step, position}];
      Entry& e = entry_for(step, position, f->instrument);
      e.faults.emplace_back(attempt, f->error);
      ++faults;
    }
  }
  if (reader.torn_tail()) spdlog::warn("replay: {}: torn last line dropped", file.string());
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
  // A rotary stage's angle is matched as an orientation (modulo a turn): the planner may visit a
  // recorded position a whole turn away from where an older plan did (-270 deg is 90 deg).
  const auto apart_deg = [](double a, double b) { return std::fabs(std::remainder(a - b, 360.0)); };
  auto matches = [&](const Entry& e) {
    return apart_deg(e.sweep_deg, sweep_deg) <= tolerance_deg_ &&
           apart_deg(e.index_deg, index_deg) <= tolerance_deg_;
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
