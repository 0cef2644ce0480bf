#include <gtest/gtest.h>

#include <unistd.h>
#include <cmath>
#include <fstream>
#include <sstream>

#include "calbench/calibration/paper_example.hpp"
#include "calbench/records/journal.hpp"
#include "engine/run_files.hpp"
#include "paper_readings.hpp"

namespace calbench::daemon {
namespace {

using nlohmann::json;

std::string slurp_file(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  return std::string((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
}

// Reading records of a noise-free paper tumble, 3 samples per position, and one dwell.
std::vector<records::Reading> paper_readings() {
  std::vector<records::Reading> readings = testing::paper_sweep_readings(36);
  const std::size_t position = readings.size();
  records::Reading dwell;
  dwell.step = 3;
  dwell.position = position;
  dwell.dwell = true;
  dwell.f_g = calibration::Vector3{0.0, 0.0, 1.0};
  dwell.channels[2] = records::ChannelSamples{"m", {10.31, 10.3102, 10.3098, 10.3101}, 0};
  dwell.time_s = 60.0;
  readings.push_back(dwell);
  return readings;
}

std::vector<calibration::Reading> rows_of(const std::vector<records::Reading>& readings) {
  std::vector<calibration::Reading> rows;
  for (const auto& r : readings) rows.push_back(records::calibration_row(r, rows.size() + 2));
  return rows;
}

TEST(RunFiles, ReadingsCsvHasOneRowPerPositionWithMeansAndStandardDeviations) {
  const std::string csv = readings_csv_text(paper_readings());
  std::istringstream in(csv);
  std::string header, first;
  std::getline(in, header);
  std::getline(in, first);
  EXPECT_EQ(header,
            "step,position,axis,angle_deg,sweep_deg,index_deg,u_x,u_y,u_z,u_x_sd_v,u_y_sd_v,u_z_sd_"
            "v,samples,f_x_g,f_y_g,"
            "f_z_g,time_s");
  EXPECT_EQ(first.substr(0, 16), "0,0,X,0,0,0,10.1");
  std::vector<std::string> fields;
  std::stringstream row(first);
  for (std::string f; std::getline(row, f, ',');) fields.push_back(f);
  ASSERT_EQ(fields.size(), 17u);
  for (int c = 9; c < 12; ++c) EXPECT_NEAR(std::stod(fields[c]), 1e-4, 1e-12) << fields[c];
  EXPECT_EQ(fields[12], "3");
  EXPECT_EQ(fields[13] + "," + fields[14] + "," + fields[15], "1,0,0");
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 1 + 109);
}

TEST(RunFiles, CalibrationOfTheCsvRecoversTheSensor) {
  const auto cal = calibrate_rows(rows_of(paper_readings()));
  ASSERT_TRUE(cal);
  const auto sensor = calibration::paper_example_sensor();
  // K2 acts on the misaligned sensed axis: K2 d^2 (about 3e-8) moves into the bias and K2 terms.
  EXPECT_NEAR((*cal)["axes"]["X"]["tumble"]["bias_v"].get<double>(), sensor.channel[0].offset_v,
              1e-6);
  EXPECT_NEAR((*cal)["axes"]["Y"]["tumble"]["k2_g_per_g2"].get<double>(),
              sensor.channel[1].k2_g_per_g2, 1e-6);
  EXPECT_TRUE(cal->contains("matrix"));
  std::string why;
  EXPECT_FALSE(calibrate_readings_csv("step,position,axis,angle_deg,u_x\n", &why));
  EXPECT_FALSE(why.empty());
}

TEST(RunFiles, ReportIsSelfContainedWithFiguresTablesAndNoise) {
  const auto readings = paper_readings();
  const std::string csv = readings_csv_text(readings);
  const json run{
      {"id", "r1"},
      {"sequence",
       {{"name", "paper-3axis"}, {"meter", {{"nplc", 10}}}, {"metadata", {{"operator", "ann"}}}}},
      {"bench", {{"mains_frequency_hz", 50}}},
      {"instruments", {{"dmm-x", "HEWLETT-PACKARD,34401A,0,11-5-2"}}},
      {"state", "completed"}};
  const std::string html = report_html(run, csv, calibrate_rows(rows_of(readings)),
                                       {std::nullopt, {readings.back()}, {}, true});
  EXPECT_EQ(std::count(html.begin(), html.end(), '<') > 100, true);
  std::size_t svgs = 0;
  for (auto at = html.find("<svg"); at != std::string::npos; at = html.find("<svg", at + 1)) ++svgs;
  EXPECT_EQ(svgs, 16u) << "five figures for each of three axes and the dwell's Allan deviation";
  EXPECT_NE(html.find("HEWLETT-PACKARD,34401A"), std::string::npos);
  EXPECT_NE(html.find("9.54 dB"), std::string::npos);
  EXPECT_NE(html.find("Three-axis linear model"), std::string::npos);
  EXPECT_EQ(html.find("<script"), std::string::npos);
  EXPECT_EQ(html.find("src="), std::string::npos) << "no external assets";
  // A report before any sweep completed still renders.
  EXPECT_NE(report_html(json::object(), "", std::nullopt, {}).find("no sweep has completed"),
            std::string::npos);
}

// The live calibration is built from the records, not from readings.csv's text: it must be the
// very calibration `calbench calibrate readings.csv --json` computes, to the last bit.
TEST(RunFiles, CalibrationFromTheRecordsEqualsCalibrationOfReadingsCsvExactly) {
  auto readings = paper_readings();
  // Means and angles that 12 significant digits do not hold exactly.
  for (auto& r : readings) {
    if (r.angle_deg) *r.angle_deg += 1.0 / 3.0;
    for (auto& ch : r.channels)
      if (ch)
        for (double& v : ch->samples_v) v += 1e-7 / 3.0;
  }
  const auto from_records = calibrate_rows(rows_of(readings));
  const auto from_text = calibrate_readings_csv(readings_csv_text(readings));
  ASSERT_TRUE(from_records && from_text);
  EXPECT_EQ(*from_records, *from_text);
  // Each row is the mean of 3 samples with their standard deviation: both ways count them.
  EXPECT_EQ(from_records->at("axes").at("X").at("readings"), 36 * 3);
}

// The report's measurement conditions come from the journal's start record: the meters as
// they were configured, not run.json read with defaults of the report's own.
TEST(RunFiles, ReportTakesTheMeterSettingsFromTheJournalsBenchSetup) {
  const json run{{"id", "r1"},
                 {"sequence", {{"meter", {{"nplc", 10}}}}},
                 {"bench", {{"mains_frequency_hz", 50}}},
                 {"state", "completed"}};
  records::BenchSetup bench;
  bench.mains_frequency_hz = 60;
  records::MeterSetup meter;
  meter.name = "dmm-x";
  meter.nplc = 1;
  meter.integration_s = 1.0 / 60;
  meter.samples_per_position = 7;
  meter.range_v = 10;
  bench.meters.push_back(meter);
  const std::string html = report_html(run, "", std::nullopt, {bench, {}, {}, false});
  EXPECT_NE(html.find("NPLC 1 at 60 Hz mains (0.0166667 s)"), std::string::npos);
  EXPECT_NE(html.find("<th>samples per position</th><td class='l'>7</td>"), std::string::npos);
  // A journal written before the records library has no setup: run.json stands in.
  const std::string legacy = report_html(run, "", std::nullopt, {});
  EXPECT_NE(legacy.find("NPLC 10 at 50 Hz mains (0.2 s)"), std::string::npos);
}

TEST(RunFiles, ReadingsCsvIsAppendedRowByRowAndMadeToAgreeWithTheJournalFirst) {
  const auto dir = std::filesystem::temp_directory_path() /
                   ("calbench-readings-csv-" + std::to_string(::getpid()));
  std::filesystem::create_directories(dir);
  const auto path = dir / "readings.csv";
  const auto readings = paper_readings();
  const std::vector<records::Reading> first(readings.begin(), readings.begin() + 3);
  const std::string expected = readings_csv_text(first);
  // A crash after the journal took the third reading, before its row: the file lacks it.
  std::ofstream(path) << readings_csv_text({readings.begin(), readings.begin() + 2});
  {
    ReadingsCsv csv(path, expected);
    EXPECT_EQ(slurp_file(path), expected);
    csv.append(readings[3]);
    csv.append(readings[4]);
  }
  EXPECT_EQ(slurp_file(path), readings_csv_text({readings.begin(), readings.begin() + 5}));
  std::filesystem::remove_all(dir);
}

}  // namespace
}  // namespace calbench::daemon
