// The simulated multisensor: nine ADXL335 summed, one element on a reference meter channel. A
// dwell of both through the 34401A emulation gives the SNR gain 10 log10(9) within its
// confidence interval when the elements are independent, and less when they share a noise.
#include <gtest/gtest.h>

#include <cmath>
#include <cstdlib>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <string>

#include "calbench/calibration/noise.hpp"
#include "calbench/instruments/bench_config.hpp"
#include "calbench/simulator/sim_bench.hpp"
#include "meter_reply.hpp"

using namespace calbench;
using calibration::Axis;
using nlohmann::json;

namespace {

json multisensor_bench(const json& multisensor) {
  std::ifstream in(std::string(CALBENCH_SOURCE_DIR) + "/config/sim-bench.json");
  json doc = json::parse(in);
  doc["simulation"]["multisensor"] = multisensor;
  for (const char* c : {"x", "y", "z"})
    doc["meters"].push_back({{"name", std::string("ref-") + c},
                             {"endpoint", "tcp://127.0.0.1:0"},
                             {"channel", std::string("ref_") + c}});
  return doc;
}

// `count` readings of every meter at rest, NPLC 1 (20 ms at 50 Hz), 10 V range.
std::map<std::string, std::vector<double>> dwell(simulator::SimBench& bench, int count) {
  std::map<std::string, std::vector<double>> out;
  for (auto& m : bench.meters()) {
    m.meter->receive("*RST;*CLS;CONF:VOLT:DC 10;VOLT:NPLC 1;SAMP:COUN 500\n", 0);
    (void)m.meter->take_output(0);
  }
  for (int done = 0; done < count; done += 500)
    for (auto& m : bench.meters()) {
      m.meter->receive("READ?\n", 0);
      const auto v = parse_readings(m.meter->take_output(0));
      out[m.config->name].insert(out[m.config->name].end(), v.begin(), v.end());
    }
  return out;
}

}  // namespace

TEST(MultisensorNoise, NineIndependentElementsGiveTenLog9WithinTheInterval) {
  const auto config =
      instruments::parse_bench_config(multisensor_bench(json::object()).dump(), "bench.json");
  ASSERT_TRUE(config.simulation->sensor.multisensor);
  const calibration::Multisensor& ms = *config.simulation->sensor.multisensor;
  ASSERT_EQ(ms.elements.size(), 9u);
  ASSERT_TRUE(config.reference_meter_for(Axis::x));
  EXPECT_EQ(config.meter_for(Axis::x)->name, "dmm-x");
  simulator::SimBench bench(config, 0.0, 5);
  const auto readings = dwell(bench, 2000);
  const auto& sensor = config.simulation->sensor;
  for (Axis axis : calibration::all_axes) {
    const int i = calibration::index_of(axis);
    const std::string c(1, char('x' + i));
    const auto& sum = readings.at("dmm-" + c);
    const auto& single = readings.at("ref-" + c);
    ASSERT_EQ(sum.size(), 2000u);
    ASSERT_EQ(single.size(), 2000u);
    const double k_single = ms.elements[ms.reference_element][i].sensitivity_v_per_g;
    const auto gain = calibration::measured_snr_gain(sum, sensor.channel[i].sensitivity_v_per_g,
                                                     single, k_single, ms.elements.size());
    EXPECT_TRUE(gain.expected_inside)
        << c << ": " << gain.gain_db << " dB in [" << gain.low_db << ", " << gain.high_db << "]";
    EXPECT_NEAR(gain.gain_db, 9.54, 0.5) << c;
    EXPECT_LT(gain.high_db - gain.low_db, 1.0) << c;  // 2000 + 2000 readings: about +/- 0.38 dB
    // The reference element reads its own 0 g offset and 0.3 V/g, not the sum's 8.6 V.
    EXPECT_NEAR(calibration::mean_of(single),
                ms.elements[0][i].offset_v + (axis == Axis::z ? k_single : 0.0), 1e-3);
  }
}

TEST(MultisensorNoise, ANoiseCommonToTheElementsIsNotAveragedOut) {
  // As large as an element's own noise on X: the gain falls to 10 log10(2 / (1/9 + 1)) = 2.6 dB.
  const json m{{"common_noise_density_g_per_sqrt_hz", {150e-6, 0, 0}}, {"sensitivity_spread", 0}};
  const auto config = instruments::parse_bench_config(multisensor_bench(m).dump(), "bench.json");
  simulator::SimBench bench(config, 0.0, 5);
  const auto readings = dwell(bench, 2000);
  const auto& ms = *config.simulation->sensor.multisensor;
  const auto gain = calibration::measured_snr_gain(
      readings.at("dmm-x"), config.simulation->sensor.channel[0].sensitivity_v_per_g,
      readings.at("ref-x"), ms.elements[0][0].sensitivity_v_per_g, 9);
  EXPECT_FALSE(gain.expected_inside) << gain.gain_db;
  EXPECT_LT(gain.low_db, ms.expected_snr_gain_db(Axis::x));
  EXPECT_GT(gain.high_db, ms.expected_snr_gain_db(Axis::x));
  EXPECT_NEAR(ms.expected_snr_gain_db(Axis::x), 2.55, 0.01);
}

TEST(MultisensorNoise, AReferenceChannelNeedsTheMultisensorAndExistingBenchesAreUnchanged) {
  json doc = multisensor_bench(json::object());
  doc["simulation"].erase("multisensor");
  try {
    (void)instruments::parse_bench_config(doc.dump(), "bench.json");
    ADD_FAILURE() << "accepted";
  } catch (const instruments::BenchConfigError& e) {
    EXPECT_EQ(e.problems().front().pointer, "/meters/3/channel") << e.what();
  }
  doc["meters"].push_back(
      {{"name", "ref-x2"}, {"endpoint", "tcp://127.0.0.1:0"}, {"channel", "ref_x"}});
  doc["simulation"]["multisensor"] = json::object();
  EXPECT_THROW((void)instruments::parse_bench_config(doc.dump(), "bench.json"),
               instruments::BenchConfigError);  // two meters on ref_x
  // sim-bench.json has no multisensor: the summed channel's noise is its own, as before.
  std::ifstream in(std::string(CALBENCH_SOURCE_DIR) + "/config/sim-bench.json");
  const auto plain = instruments::parse_bench_config(json::parse(in).dump(), "sim-bench.json");
  EXPECT_FALSE(plain.simulation->sensor.multisensor);
  EXPECT_NEAR(plain.simulation->sensor.reading_noise_v(Axis::x, 0.2), 5e-5 * std::sqrt(2.5) * 1.58,
              1e-15);
}

TEST(MultisensorNoise, TheShippedMultisensorBenchHasNineElementsAndThreeReferences) {
  const auto config = instruments::load_bench_config(std::string(CALBENCH_SOURCE_DIR) +
                                                     "/config/sim-multisensor.json");
  ASSERT_TRUE(config.simulation && config.simulation->sensor.multisensor);
  EXPECT_EQ(config.simulation->sensor.multisensor->elements.size(), 9u);
  for (Axis axis : calibration::all_axes) {
    ASSERT_TRUE(config.reference_meter_for(axis));
    ASSERT_TRUE(config.meter_for(axis));
    EXPECT_NE(config.reference_meter_for(axis)->name, config.meter_for(axis)->name);
  }
}
