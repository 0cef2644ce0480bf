#include "calbench/records/conditions.hpp"

#include <algorithm>

#include "calbench/records/journal.hpp"

namespace calbench::records {

void ConditionsSummary::add(const Conditions& c) {
  instrument = c.instrument;
  if (count == 0) {
    temperature_min_degc = temperature_max_degc = c.temperature_degc;
    first_time_s = c.time_s;
  }
  temperature_min_degc = std::min(temperature_min_degc, c.temperature_degc);
  temperature_max_degc = std::max(temperature_max_degc, c.temperature_degc);
  temperature_sum_degc += c.temperature_degc;
  last_time_s = c.time_s;
  ++count;
  if (c.relative_humidity_pct) {
    const double rh = *c.relative_humidity_pct;
    if (humidity_count == 0) humidity_min_pct = humidity_max_pct = rh;
    humidity_min_pct = std::min(humidity_min_pct, rh);
    humidity_max_pct = std::max(humidity_max_pct, rh);
    humidity_sum_pct += rh;
    ++humidity_count;
  }
}

nlohmann::json to_json(const ConditionsSummary& c) {
  nlohmann::json humidity = nullptr;
  if (const auto mean = c.humidity_mean_pct())
    humidity = {{"min", c.humidity_min_pct}, {"max", c.humidity_max_pct}, {"mean", *mean}};
  return {{"instrument", c.instrument},
          {"readings", c.count},
          {"temperature_degc",
           {{"min", c.temperature_min_degc},
            {"max", c.temperature_max_degc},
            {"mean", c.temperature_mean_degc()}}},
          {"relative_humidity_pct", std::move(humidity)},
          {"first_time_s", c.first_time_s},
          {"last_time_s", c.last_time_s}};
}

std::optional<ConditionsSummary> run_conditions(const std::filesystem::path& journal) {
  JournalReader reader(journal);
  std::optional<ConditionsSummary> summary;
  while (const std::optional<Record> r = reader.next_without_calibrations())
    if (const auto* c = r->get<Conditions>()) {
      if (!summary) summary.emplace();
      summary->add(*c);
    }
  return summary;
}

nlohmann::json run_conditions_json(const std::filesystem::path& journal) {
  const std::optional<ConditionsSummary> summary = run_conditions(journal);
  return summary ? to_json(*summary) : nlohmann::json(nullptr);
}

}  // namespace calbench::records
