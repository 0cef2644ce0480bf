// The engine's reads of the bench's environment sensor: at the start and the end of every
// sweep and, when the bench config asks, before every N-th position. A read goes through the
// bounded retry as a meter's does (its faults are `fault` records naming the sensor); when it
// still fails, a required sensor (the default) fails the run with the sensor's error, and an
// optional one leaves the fault journaled and the run going on.
#include <chrono>

#include "bench_io.hpp"
#include "campaign.hpp"
#include "campaign_retry.hpp"

namespace calbench::daemon {

void Campaign::record_conditions(const PlannedPosition& p, bool before) {
  if (!bench_.environment) return;
  const instruments::EnvironmentConfig& sensor = *bench_.environment;
  const char* when = nullptr;
  for (const auto& [first, last] : plan_.sweeps) {
    if (before && p.index == first) when = "sweep_start";
    if (!before && p.index == last) when = "sweep_end";
  }
  const std::size_t every = sensor.read_every_positions;
  if (!when && before && every > 0 && p.index % every == 0) when = "positions";
  if (!when) return;
  RoomConditions read;
  try {
    read = with_retry("environment", &p, [&] { return io_.read_environment(); });
  } catch (const BenchFault&) {
    if (sensor.required) throw;
    return;  // journaled by the retry; the run goes on without this record
  }
  records::Conditions c;
  c.instrument = sensor.name;
  c.temperature_degc = read.temperature_degc;
  c.relative_humidity_pct = read.relative_humidity_pct;
  c.when = when;
  c.step = p.step;
  c.position = p.index;
  c.time_s =
      std::chrono::duration<double>(std::chrono::system_clock::now().time_since_epoch()).count() -
      run_start_unix_s_;
  journal(std::move(c));
}

}  // namespace calbench::daemon
