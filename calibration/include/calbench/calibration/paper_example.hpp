// The shipped example data set (calibration/data/paper-example.csv): a simulated tumble of the
// paper's multisensor, made reproducibly so that the file can be regenerated and checked.
#pragma once

#include <cstdint>
#include <string>

#include "calbench/calibration/sensor_model.hpp"

namespace calbench::calibration {

struct PaperExampleSettings {
  int positions_per_axis = 36;  // 10 degree steps
  int readings_per_position = 5;
  double integration_time_s = 0.2;  // NPLC 10 at 50 Hz
  std::uint64_t seed = 20180101;
};

// The truth behind the example: the paper's sensitivities, offsets chosen so that the paper's
// additive constants (which contain K1 K2 / 2) come out as its Table 1, a small K2 and
// misalignment per channel, and the paper multisensor's noise.
SensorModel paper_example_sensor();

// The specific force (g) on the sensor when `axis` is under test at `angle_deg`: the axis
// points up at 0 deg and turns towards the next axis (X towards Y, Y towards Z, Z towards X).
Vector3 paper_example_force_g(Axis axis, double angle_deg);

// The CSV text, header included.
std::string make_paper_example_csv(const PaperExampleSettings& settings = {});

}  // namespace calbench::calibration
