// Each fit on the paper's test: 108 positions (36 per axis) x 3 channels.
#include <benchmark/benchmark.h>

#include <sstream>

#include "calbench/calibration/calibrate.hpp"
#include "calbench/calibration/paper_example.hpp"

namespace {

using namespace calbench::calibration;

std::vector<Position> paper_positions() {
  PaperExampleSettings settings;
  settings.readings_per_position = 1;
  const SensorModel sensor = paper_example_sensor();
  NormalSource noise(1);
  std::vector<Reading> readings;
  for (Axis axis : all_axes)
    for (int k = 0; k < 36; ++k) {
      Reading r;
      r.axis_under_test = axis;
      r.angle_deg = 10.0 * k;
      r.specific_force_g = paper_example_force_g(axis, *r.angle_deg);
      for (Axis c : all_axes)
        r.output[index_of(c)] =
            sensor.noiseless_output_v(c, *r.specific_force_g) + 1e-4 * noise.next();
      readings.push_back(r);
    }
  return group_positions(readings);
}

const std::vector<Position> positions = paper_positions();

void BM_Paper(benchmark::State& state) {
  for (auto _ : state)
    for (Axis a : all_axes) benchmark::DoNotOptimize(fit_paper(positions, a));
}
void BM_Tumble(benchmark::State& state) {
  for (auto _ : state)
    for (Axis a : all_axes) benchmark::DoNotOptimize(fit_tumble(positions, a));
}
void BM_Matrix(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(fit_matrix(positions));
}
void BM_Norm(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(fit_norm(positions));
}
void BM_All(benchmark::State& state) {
  for (auto _ : state) benchmark::DoNotOptimize(calibrate(positions, Method::all));
}

BENCHMARK(BM_Paper)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Tumble)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Matrix)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_Norm)->Unit(benchmark::kMicrosecond);
BENCHMARK(BM_All)->Unit(benchmark::kMicrosecond);

}  // namespace

BENCHMARK_MAIN();
