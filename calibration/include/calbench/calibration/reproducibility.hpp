// Reproducibility across mounts: the same sensor calibrated in N mounts (taken off the fixture
// and put back between them, as sequences/remount-3axis.json does with an operator prompt), the
// standard deviation of the N per-mount results as a Type A term (JCGM 100 4.2: the mean of N
// observations, u = s / sqrt(N), nu = N - 1) in the budget of the result of all mounts together.
// Pure: no I/O.
#pragma once

#include <cstddef>
#include <span>
#include <vector>

#include "calbench/calibration/calibrate.hpp"
#include "calbench/calibration/types.hpp"

namespace calbench::calibration {

struct Reproducibility {
  std::size_t mounts = 0;
  double mean = 0;
  double std_dev = 0;               // s, the (N - 1) sample standard deviation of the results
  double standard_uncertainty = 0;  // s / sqrt(N): of the mean of the N mounts
  double dof = 0;                   // N - 1
};

// Throws CalibrationError for fewer than two results or one that is not finite.
Reproducibility reproducibility_of(std::span<const double> per_mount_results);

// The mounts of one axis: where the rows measure every angle of the axis the same number
// N >= 2 of times, the k-th measurement of each angle (in the rows' order) belongs to mount k.
// Empty when the axis is not measured so (once, or some angles more often than others).
std::vector<std::vector<Reading>> mounts_of_axis(std::span<const Reading> rows, Axis axis);

// For every axis of `result` with a tumble budget whose rows form N >= 2 mounts: each mount
// calibrated on its own (the tumble model, its budget by the law of propagation only), and
// every budgeted quantity given the row "reproducibility over N mounts" (Type A, normal,
// u(x) = s, c = 1 / sqrt(N), nu = N - 1), with u_c, nu_eff, k and U combined again. The Monte
// Carlo interval, which propagates one sweep's inputs, is left as it was (the row says so).
// Returns the number of axes given the term.
std::size_t add_reproducibility(CalibrationResult& result, std::span<const Reading> rows,
                                const CalibrationOptions& options);
std::size_t add_reproducibility(CalibrationResult& result, std::span<const PackedReading> rows,
                                const CalibrationOptions& options);

// The name of the row the term has in a budget (its `source` starts so).
inline constexpr const char* reproducibility_source = "reproducibility over";

}  // namespace calbench::calibration
