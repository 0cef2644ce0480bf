// Issue 11 item 3: the report measures the multisensor's SNR gain per axis from a dwell of the
// summed output and its single-element reference (ref_x..), with its 95 % interval beside
// 10 log10 N, and shows each channel's meter noise floor (range, NPLC) beside its noise.
#include <gtest/gtest.h>

#include <cmath>

#include "calbench/calibration/noise.hpp"
#include "calbench/calibration/sensor_model.hpp"
#include "engine/run_files.hpp"

namespace calbench::daemon {
namespace {

using nlohmann::json;

records::ChannelSamples channel(const std::vector<double>& v) { return {"m", v, 0}; }

records::Record reading(std::size_t position, bool dwell, const calibration::Vector3& f,
                        const std::vector<double>& u, const std::vector<double>& ref) {
  records::Reading r;
  r.position = position;
  r.dwell = dwell;
  r.f_g = f;
  r.channels[0] = channel(u);
  if (!ref.empty()) r.reference_channels[0] = channel(ref);
  return {r, ""};
}

// A sweep of X (12 positions) and a dwell of 500 readings, sum and reference, from the
// simulator's multisensor model; NPLC 10 at 50 Hz.
std::vector<records::Record> multisensor_records(const calibration::SensorModel& sensor) {
  calibration::NormalSource noise(9), reference(10);
  std::vector<records::Record> records{{records::Start{}, ""}};
  const double t = 0.2;
  for (int k = 0; k < 12; ++k) {
    const double a = 30.0 * k * 3.14159265358979 / 180;
    const calibration::Vector3 f{std::cos(a), std::sin(a), 0};
    std::vector<double> u, r;
    for (int s = 0; s < 5; ++s) {
      u.push_back(sensor.sample_v(calibration::Axis::x, f, t, noise));
      r.push_back(sensor.reference_sample_v(calibration::Axis::x, f, t, reference));
    }
    records.push_back(reading(std::size_t(k), false, f, u, r));
  }
  std::vector<double> u, r;
  for (int s = 0; s < 500; ++s) {
    u.push_back(sensor.sample_v(calibration::Axis::x, {0, 0, 1}, t, noise));
    r.push_back(sensor.reference_sample_v(calibration::Axis::x, {0, 0, 1}, t, reference));
  }
  records.push_back(reading(12, true, {0, 0, 1}, u, r));
  return records;
}

TEST(ReportNoise, MeasuredGainWithItsIntervalBesideTenLogNAndTheMeterFloor) {
  calibration::SensorModel sensor = calibration::paper_multisensor();
  sensor.multisensor = calibration::adxl335_multisensor(9, 4);
  const auto records = multisensor_records(sensor);
  const json run{
      {"id", "n1"},
      {"state", "completed"},
      {"sequence", {{"meter", {{"nplc", 10}, {"range_v", 10}, {"autozero", "on"}}}}},
      {"bench",
       {{"mains_frequency_hz", 50}, {"simulation", {{"multisensor", {{"elements", 9}}}}}}}};
  const std::string html =
      report_html(run, "", std::nullopt, report_data(derive_from_records(records)));
  // The same estimate the report makes, from the same readings and swept sensitivities.
  const auto& dwell = *records.back().get<records::Reading>();
  const auto sum = dwell.channels[0]->samples_v;
  const auto single = dwell.reference_channels[0]->samples_v;
  const double k_single = sensor.multisensor->elements[0][0].sensitivity_v_per_g;
  const auto g = calibration::measured_snr_gain(sum, 1.58, single, k_single, 9);
  ASSERT_TRUE(g.expected_inside) << g.gain_db;
  char gain[32], interval[64];
  std::snprintf(gain, sizeof gain, "<td>%.2f</td>", g.gain_db);
  std::snprintf(interval, sizeof interval, "[%.2f, %.2f]", g.low_db, g.high_db);
  // The swept sensitivities equal the model's to ~1e-4: the printed figures agree to 0.01 dB.
  EXPECT_NE(html.find("SNR gain of the summed multisensor"), std::string::npos);
  EXPECT_NE(html.find(gain), std::string::npos) << gain;
  EXPECT_NE(html.find(interval), std::string::npos) << interval;
  EXPECT_NE(html.find("<td>9.54 <small>(N = 9)</small></td>"), std::string::npos);
  EXPECT_NE(html.find("consistent with independent elements"), std::string::npos);
  // The meter's floor at 10 V, NPLC 10: no noise adder, resolution 1e-5 V / sqrt(12) = 2.9e-6 V.
  EXPECT_NE(html.find("2.9e-06 <small>(10 V, NPLC 10)</small>"), std::string::npos);
  EXPECT_NE(html.find("sensor ("), std::string::npos);
  // Allan deviation and noise density curves, per axis with both channels.
  EXPECT_NE(html.find("Allan deviation, position 12, x (blue sum, orange one element)"),
            std::string::npos);
  EXPECT_NE(html.find("Noise density, position 12, x"), std::string::npos);
}

TEST(ReportNoise, AChannelBelowThreeTimesTheMeterFloorIsMarkedMeterLimited) {
  // A quiet channel read at NPLC 0.02 on the 10 V range: the noise adder is 0.01 % of range
  // + 20 uV = 1.02 mV, far above a 10 uV noise.
  calibration::NormalSource noise(2);
  std::vector<double> u;
  for (int s = 0; s < 200; ++s) u.push_back(8.6 + 10e-6 * noise.next());
  records::Reading quiet;
  quiet.dwell = true;
  quiet.f_g = calibration::Vector3{0, 0, 1};
  quiet.channels[2] = channel(u);
  const std::vector<records::Record> records{{quiet, ""}};
  const json run{{"sequence", {{"meter", {{"nplc", 0.02}, {"range_v", "auto"}}}}},
                 {"bench", {{"mains_frequency_hz", 50}}}};
  const std::string html =
      report_html(run, "", std::nullopt, report_data(derive_from_records(records)));
  EXPECT_NE(html.find("<small>(10 V, NPLC 0.02)</small>"), std::string::npos);  // autorange
  EXPECT_NE(html.find("meter-limited"), std::string::npos);
  EXPECT_NE(html.find("needs a single-sensor reference channel"), std::string::npos);
}

}  // namespace
}  // namespace calbench::daemon
