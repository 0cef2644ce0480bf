#include <gtest/gtest.h>

#include <cmath>
#include <sstream>

#include "calbench/calibration/readings_csv.hpp"
#include "calbench/calibration/types.hpp"

namespace calbench::calibration {
namespace {

std::vector<Reading> parse(const std::string& text) {
  std::istringstream in(text);
  return parse_readings_csv(in, "data.csv");
}

// Returns the message of the InputError the text raises, checking its line and column.
std::string error_of(const std::string& text, std::size_t line, std::size_t column) {
  try {
    parse(text);
  } catch (const InputError& e) {
    EXPECT_EQ(e.source(), "data.csv");
    EXPECT_EQ(e.line(), line) << e.what();
    EXPECT_EQ(e.column(), column) << e.what();
    return e.what();
  }
  ADD_FAILURE() << "no error for:\n" << text;
  return {};
}

TEST(ReadingsCsv, ColumnsInAnyOrderUnknownIgnoredEmptyCellsAllowed) {
  const auto r = parse(
      "operator,u_z,angle_deg,axis,u_x,f_z_g,f_y_g,f_x_g\r\n"
      "ann,8.65,90,X,8.58,0,1,0\r\n"
      "# a comment\n"
      "\n"
      "bob,,180,x,6.99,,,\n");
  ASSERT_EQ(r.size(), 2u);
  EXPECT_EQ(r[0].axis_under_test, Axis::x);
  EXPECT_DOUBLE_EQ(*r[0].angle_deg, 90);
  EXPECT_DOUBLE_EQ(*r[0].output[0], 8.58);
  EXPECT_FALSE(r[0].output[1]);
  EXPECT_DOUBLE_EQ(*r[0].output[2], 8.65);
  ASSERT_TRUE(r[0].specific_force_g);
  EXPECT_DOUBLE_EQ((*r[0].specific_force_g)[1], 1.0);
  EXPECT_EQ(r[0].source_line, 2u);
  EXPECT_FALSE(r[1].output[2]);
  EXPECT_FALSE(r[1].specific_force_g);
  EXPECT_EQ(r[1].source_line, 5u);
}

TEST(ReadingsCsv, ReadingsInThe34401AFormatWithTheirPlusSign) {
  const auto r = parse("axis,angle_deg,u_x\nX,+10,+1.02345678E+01\nX,-10,-1.5E-03\n");
  EXPECT_DOUBLE_EQ(*r[0].output[0], 10.2345678);
  EXPECT_DOUBLE_EQ(*r[0].angle_deg, 10.0);
  EXPECT_DOUBLE_EQ(*r[1].output[0], -1.5e-3);
  EXPECT_THROW(parse("axis,angle_deg,u_x\nX,0,+-1\n"), InputError);
}

TEST(ReadingsCsv, NormOnlyDataNeedsNoAxis) {
  const auto r = parse("u_x,u_y,u_z\n33102.28,33331.27,36433.26\n");
  ASSERT_EQ(r.size(), 1u);
  EXPECT_FALSE(r[0].axis_under_test);
}

TEST(ReadingsCsv, ErrorsNameTheLineTheColumnAndTheReason) {
  EXPECT_NE(error_of("axis,angle_deg,u_x\nX,10,abc\n", 2, 3).find("u_x \"abc\" is not a number"),
            std::string::npos);
  EXPECT_NE(error_of("axis,angle_deg,u_x\nX,10,9.90000000E+37\n", 2, 3).find("overload"),
            std::string::npos);
  EXPECT_NE(error_of("axis,angle_deg,u_x\nX,nan,8\n", 2, 2).find("not a finite"),
            std::string::npos);
  EXPECT_NE(error_of("axis,angle_deg,u_x\nW,10,8\n", 2, 1).find("not X, Y or Z"),
            std::string::npos);
  EXPECT_NE(error_of("axis,angle_deg,u_x\nX,10\n", 2, 0).find("2 fields where the header has 3"),
            std::string::npos);
  EXPECT_NE(error_of("axis,angle_deg,u_x,u_y\nY,10,8,\n", 2, 0).find("needs u_y"),
            std::string::npos);
  EXPECT_NE(error_of("axis,angle_deg,u_x,f_x_g,f_y_g,f_z_g\nX,0,8,1,,0\n", 2, 0).find("all filled"),
            std::string::npos);
  EXPECT_NE(error_of("axis,angle_deg,u_x,f_x_g\n", 1, 0).find("f_x_g, f_y_g, f_z_g"),
            std::string::npos);
  EXPECT_NE(error_of("axis,angle_deg\nX,10\n", 1, 0).find("no output column"), std::string::npos);
  EXPECT_NE(error_of("axis,u_x,u_x\n", 1, 3).find("appears twice"), std::string::npos);
  EXPECT_NE(error_of("", 0, 0).find("empty"), std::string::npos);
  EXPECT_NE(error_of("axis,angle_deg,u_x\n", 0, 0).find("no readings"), std::string::npos);
  EXPECT_NE(error_of("axis,angle_deg,u_x,u_y\nX,10,,\n", 2, 0).find("needs u_x"),
            std::string::npos);
}

// The header daemon/engine/run_files.cpp writes.
const std::string daemon_header =
    "step,position,axis,angle_deg,sweep_deg,index_deg,u_x,u_y,u_z,u_x_sd_v,u_y_sd_v,u_z_sd_v,"
    "samples,f_x_g,f_y_g,f_z_g,time_s\n";
// A row of it with the given cells for u_x, u_y, u_z, their sd and samples (columns 7 to 13).
std::string daemon_row(const std::string& outputs_sds_samples) {
  return "2,0,X,0,0,90," + outputs_sds_samples + ",1,0,0,12.5\n";
}

TEST(ReadingsCsv, TheDaemonsColumnsAreReadPerChannel) {
  const auto r = parse(daemon_header + daemon_row("+8.58,8.47,8.65,1.2e-4,0,9.5E-05,5") +
                       daemon_row("8.5801,8.4702,8.6503,,,,1") + daemon_row("8.5802,,8.65,,,,"));
  ASSERT_EQ(r.size(), 3u);
  EXPECT_DOUBLE_EQ(*r[0].output[0], 8.58);
  for (std::size_t c = 0; c < 3; ++c) EXPECT_EQ(r[0].samples[c], 5u) << c;
  EXPECT_DOUBLE_EQ(*r[0].output_sd_v[0], 1.2e-4);
  EXPECT_DOUBLE_EQ(*r[0].output_sd_v[1], 0.0);  // a constant signal (or a coarse meter)
  EXPECT_DOUBLE_EQ(*r[0].output_sd_v[2], 9.5e-5);
  EXPECT_EQ(r[1].samples[0], 1u);
  EXPECT_FALSE(r[1].output_sd_v[0]);
  // samples empty: one reading, as in a file without the column; u_y empty has no count.
  EXPECT_FALSE(r[2].samples[0]);
  EXPECT_FALSE(r[2].samples[1]);
  EXPECT_FALSE(r[2].output_sd_v[2]);
}

TEST(ReadingsCsv, WithoutTheColumnsEveryRowIsOneReading) {
  const auto r = parse("axis,angle_deg,u_x,u_y\nX,0,8.58,8.47\nX,0,8.60,8.49\n");
  ASSERT_EQ(r.size(), 2u);
  for (const Reading& row : r)
    for (std::size_t c = 0; c < 3; ++c) {
      EXPECT_FALSE(row.samples[c]);
      EXPECT_FALSE(row.output_sd_v[c]);
    }
  const auto p = group_positions(r);
  ASSERT_EQ(p.size(), 1u);
  EXPECT_EQ(p[0].channel[0].count, 2u);
  EXPECT_NEAR(p[0].channel[0].mean, 8.59, 1e-12);
  EXPECT_NEAR(p[0].channel[0].std_dev, 0.02 / std::sqrt(2.0), 1e-12);
  // A samples column alone: means of n readings whose scatter is not known.
  const auto q = group_positions(parse("axis,angle_deg,u_x,samples\nX,0,8.58,4\n"));
  EXPECT_EQ(q[0].channel[0].count, 4u);
  EXPECT_TRUE(std::isnan(q[0].channel[0].std_dev));
}

TEST(ReadingsCsv, BadCountsAndDeviationsNameLineAndColumn) {
  struct Bad {
    std::string cells;  // u_x, u_y, u_z, their sd and samples (columns 7 to 13)
    std::size_t column;
    std::string reason;
  };
  const std::vector<Bad> bad_rows{
      {"8.58,8.47,8.65,-1e-4,1e-4,1e-4,5", 10, "u_x_sd_v \"-1e-4\" is negative"},
      {"8.58,8.47,8.65,1e-4,abc,1e-4,5", 11, "u_y_sd_v \"abc\" is not a number"},
      {"8.58,8.47,8.65,1e-4,1e-4,inf,5", 12, "not a finite number"},
      {"8.58,8.47,8.65,1e-4,1e-4,1e-4,0", 13, "samples is 0"},
      {"8.58,8.47,8.65,,,,2.5", 13, "is not a whole number of samples"},
      {"8.58,8.47,8.65,,,,-3", 13, "is not a whole number of samples"},
      {"8.58,8.47,8.65,,,,5x", 13, "is not a whole number of samples"},
      {"8.58,8.47,8.65,,,,1e3", 13, "is not a whole number of samples"},
      {"8.58,8.47,8.65,,,,99999999999999999999999", 13, "out of range"},
      // A standard deviation needs at least two samples, and the output it belongs to.
      {"8.58,8.47,8.65,,1e-4,,1", 11, "samples = 1"},
      {"8.58,8.47,8.65,,,1e-4,", 12, "samples empty"},
      {"8.58,,8.65,,1e-4,,5", 11, "u_y_sd_v is given but u_y is empty"}};
  // Line 3: after the header and a good row.
  const std::string ok = daemon_header + daemon_row("8.58,8.47,8.65,1e-4,1e-4,1e-4,5");
  for (const Bad& b : bad_rows)
    EXPECT_NE(error_of(ok + daemon_row(b.cells), 3, b.column).find(b.reason), std::string::npos)
        << b.cells;
  // In the header: a standard deviation column without samples, or without its output.
  EXPECT_NE(error_of("axis,angle_deg,u_x,u_x_sd_v\nX,0,8.58,1e-4\n", 1, 4)
                .find("needs a \"samples\" column"),
            std::string::npos);
  EXPECT_NE(error_of("axis,angle_deg,u_x,samples,u_z_sd_v\nX,0,8.58,5,1e-4\n", 1, 5)
                .find("needs the output column \"u_z\""),
            std::string::npos);
  EXPECT_NE(error_of("axis,u_x,samples,samples\n", 1, 4).find("appears twice"), std::string::npos);
}

TEST(ReadingsCsv, MissingFileIsAnInputError) {
  EXPECT_THROW(read_readings_csv("/nonexistent/readings.csv"), InputError);
}

TEST(ReadingsCsv, QuotedFields) {
  const auto fields = split_csv_line(R"(a,"b,c","d ""e""",)");
  ASSERT_EQ(fields.size(), 4u);
  EXPECT_EQ(fields[1], "b,c");
  EXPECT_EQ(fields[2], "d \"e\"");
  EXPECT_EQ(fields[3], "");
}

}  // namespace
}  // namespace calbench::calibration
