// The report's environmental conditions: what the bench's environment sensor measured over the
// run, with the extremes a certificate states ("23.1 deg C (22.9 to 23.4 deg C)"). A run
// without a sensor shows what it always did: the sequence's declared temperature, or "not
// recorded".
#include <ostream>

#include "report_parts.hpp"

namespace calbench::daemon::report {

void write_environment_rows(std::ostream& h, const ReportRun& run, const ReportData& data) {
  if (!data.conditions || data.conditions->count == 0) {
    h << "<tr><th>temperature</th><td class='l'>"
      << (run.temperature_c ? escape(*run.temperature_c) + " &deg;C" : std::string("not recorded"))
      << "</td></tr>";
    return;
  }
  const records::ConditionsSummary& c = *data.conditions;
  const std::string readings = std::to_string(c.count) + " reading" + (c.count == 1 ? "" : "s");
  h << "<tr><th>temperature</th><td class='l'>" << fmt(c.temperature_mean_degc(), "%.1f")
    << " &deg;C mean (min " << fmt(c.temperature_min_degc, "%.1f") << " &deg;C, max "
    << fmt(c.temperature_max_degc, "%.1f") << " &deg;C; " << readings << " of "
    << escape(c.instrument) << " at the start and the end of each sweep)</td></tr>";
  if (const auto rh = c.humidity_mean_pct())
    h << "<tr><th>relative humidity</th><td class='l'>" << fmt(*rh, "%.1f") << " % mean (min "
      << fmt(c.humidity_min_pct, "%.1f") << " %, max " << fmt(c.humidity_max_pct, "%.1f")
      << " %)</td></tr>";
  if (run.temperature_c)
    h << "<tr><th>declared temperature</th><td class='l'>" << escape(*run.temperature_c)
      << " &deg;C (the sequence's metadata; the budget uses the measured one)</td></tr>";
}

}  // namespace calbench::daemon::report
