// Reading records of the paper's sensor turned through its three sweeps, as the engine journals
// them: the tests' runs of the paper campaign, at 10 degrees or finer.
#pragma once

#include <cstddef>
#include <functional>
#include <vector>

#include "calbench/calibration/paper_example.hpp"
#include "calbench/records/records.hpp"

namespace calbench::daemon::testing {

// `per_axis` equal steps a sweep, three samples a position (the position's output and 100 uV
// either side), half a second apart. `scatter_v`, where given, is added to each output and
// once more to its middle sample, in that order; without it the tumble is free of noise.
inline std::vector<records::Reading> paper_sweep_readings(
    int per_axis, const std::function<double()>& scatter_v = {}) {
  const calibration::SensorModel sensor = calibration::paper_example_sensor();
  const auto scatter = [&] { return scatter_v ? scatter_v() : 0.0; };
  std::vector<records::Reading> readings;
  std::size_t position = 0;
  for (calibration::Axis axis : calibration::all_axes)
    for (int k = 0; k < per_axis; ++k) {
      const double angle = 360.0 * k / per_axis;
      const calibration::Vector3 f = calibration::paper_example_force_g(axis, angle);
      records::Reading r;
      r.step = std::size_t(calibration::index_of(axis));
      r.position = position++;
      r.axis = axis;
      r.angle_deg = angle;
      r.commanded_deg = r.measured_deg = {angle, 0.0};
      r.f_g = f;
      for (calibration::Axis c : calibration::all_axes) {
        const double u = sensor.noiseless_output_v(c, f) + scatter();
        r.channels[std::size_t(calibration::index_of(c))] =
            records::ChannelSamples{"m", {u - 1e-4, u + scatter(), u + 1e-4}, 0};
      }
      r.time_s = 0.5 * double(position);
      readings.push_back(r);
    }
  return readings;
}

}  // namespace calbench::daemon::testing
