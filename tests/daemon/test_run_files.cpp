#include <gtest/gtest.h>

#include <cmath>
#include <sstream>

#include "calbench/calibration/paper_example.hpp"
#include "engine/run_files.hpp"

namespace calbench::daemon {
namespace {

using nlohmann::json;

// Journal reading records of a noise-free paper tumble, 5 samples per position.
std::vector<json> paper_records() {
  const auto sensor = calibration::paper_example_sensor();
  std::vector<json> records{{{"type", "start"}}};
  std::size_t position = 0;
  for (calibration::Axis axis : calibration::all_axes)
    for (int k = 0; k < 36; ++k) {
      const double angle = 10.0 * k;
      const auto f = calibration::paper_example_force_g(axis, angle);
      json channels = json::object();
      for (calibration::Axis c : calibration::all_axes) {
        const double u = sensor.noiseless_output_v(c, f);
        channels[std::string("u_") + char(std::tolower(calibration::name_of(c)))] = {
            {"meter", "m"}, {"samples_v", {u - 1e-4, u, u + 1e-4}}, {"overloads", 0}};
      }
      records.push_back({{"type", "reading"},
                         {"step", calibration::index_of(axis)},
                         {"position", position++},
                         {"axis", std::string(1, calibration::name_of(axis))},
                         {"angle_deg", angle},
                         {"dwell", false},
                         {"measured_deg", {{"sweep", angle}, {"index", 0.0}}},
                         {"f_g", {f[0], f[1], f[2]}},
                         {"channels", channels},
                         {"time_s", 0.5 * double(position)}});
    }
  records.push_back(
      {{"type", "reading"},
       {"step", 3},
       {"position", position},
       {"axis", nullptr},
       {"angle_deg", nullptr},
       {"dwell", true},
       {"measured_deg", {{"sweep", 0.0}, {"index", 0.0}}},
       {"f_g", {0.0, 0.0, 1.0}},
       {"channels", {{"u_z", {{"meter", "m"}, {"samples_v", {10.31, 10.3102, 10.3098, 10.3101}}}}}},
       {"time_s", 60.0}});
  return records;
}

TEST(RunFiles, ReadingsCsvHasOneRowPerPositionWithMeansAndStandardDeviations) {
  const std::string csv = readings_csv_from_journal(paper_records());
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
  const auto cal = calibrate_readings_csv(readings_csv_from_journal(paper_records()));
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
  const auto records = paper_records();
  const std::string csv = readings_csv_from_journal(records);
  const json run{
      {"id", "r1"},
      {"sequence",
       {{"name", "paper-3axis"}, {"meter", {{"nplc", 10}}}, {"metadata", {{"operator", "ann"}}}}},
      {"bench", {{"mains_frequency_hz", 50}}},
      {"instruments", {{"dmm-x", "HEWLETT-PACKARD,34401A,0,11-5-2"}}},
      {"state", "completed"}};
  const std::string html = report_html(run, csv, calibrate_readings_csv(csv), records);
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

}  // namespace
}  // namespace calbench::daemon
