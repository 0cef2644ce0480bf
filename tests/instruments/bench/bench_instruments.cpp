// Driver overhead per exchange over loopback, against the tests' fake peers (which answer at
// once): what the daemon pays per position besides the instruments' own time.
#include <benchmark/benchmark.h>

#include "../fake_meter.hpp"
#include "../fake_stage.hpp"
#include "calbench/instruments/meter_34401a.hpp"
#include "calbench/instruments/modbus_stage.hpp"

namespace ci = calbench::instruments;
using calbench::test::FakeMeter;
using calbench::test::FakeStage;

static void BM_ScpiQueryLan(benchmark::State& state) {
  FakeMeter fake(FakeMeter::Link::tcp, false);
  ci::ScpiSession session("dmm", ci::parse_scpi_uri(fake.uri()));
  session.open();
  for (auto _ : state) benchmark::DoNotOptimize(session.query("*IDN?"));
}
BENCHMARK(BM_ScpiQueryLan)->Unit(benchmark::kMicrosecond);

static void BM_ScpiQueryPty(benchmark::State& state) {
  FakeMeter fake(FakeMeter::Link::pty, true);
  ci::ScpiSession session("dmm", ci::parse_scpi_uri(fake.uri()));
  session.open();
  for (auto _ : state) benchmark::DoNotOptimize(session.query("*IDN?"));
}
BENCHMARK(BM_ScpiQueryPty)->Unit(benchmark::kMicrosecond);

static void BM_Measure100SamplesLan(benchmark::State& state) {
  FakeMeter fake(FakeMeter::Link::tcp, false);
  ci::MeterOptions o;
  o.time_scale = 0;
  ci::Meter34401A meter("dmm", ci::parse_scpi_uri(fake.uri()), o);
  meter.open();
  ci::Meter34401AConfig c;
  c.sample_count = 100;
  meter.configure(c);
  for (auto _ : state) benchmark::DoNotOptimize(meter.measure());
}
BENCHMARK(BM_Measure100SamplesLan)->Unit(benchmark::kMicrosecond);

static void BM_StageReadStateTcp(benchmark::State& state) {
  FakeStage fake(FakeStage::Link::tcp, ci::generic_profile());
  ci::ModbusStage stage("sweep", ci::parse_modbus_uri(fake.uri(1)), ci::generic_profile());
  for (auto _ : state) benchmark::DoNotOptimize(stage.read_state());
}
BENCHMARK(BM_StageReadStateTcp)->Unit(benchmark::kMicrosecond);

static void BM_StageReadStateRtu(benchmark::State& state) {
  FakeStage fake(FakeStage::Link::rtu, ci::generic_profile());
  ci::ModbusStage stage("sweep", ci::parse_modbus_uri(fake.uri(1)), ci::generic_profile());
  for (auto _ : state) benchmark::DoNotOptimize(stage.read_state());
}
BENCHMARK(BM_StageReadStateRtu)->Unit(benchmark::kMicrosecond);

BENCHMARK_MAIN();
