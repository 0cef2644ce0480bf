#include <gtest/gtest.h>

#include <sstream>

#include "calbench/calibration/readings_csv.hpp"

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
