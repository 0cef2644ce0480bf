// A readings CSV saved by a spreadsheet starts with a UTF-8 byte order mark: the same data, the
// same calibration.
#include <gtest/gtest.h>

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "calbench/calibration/calibrate.hpp"
#include "calbench/calibration/readings_csv.hpp"
#include "calbench/calibration/result_json.hpp"

namespace calbench::calibration {
namespace {

std::string paper_example_text() {
  std::ifstream in(std::string(CALBENCH_SOURCE_DIR) + "/calibration/data/paper-example.csv",
                   std::ios::binary);
  std::ostringstream s;
  s << in.rdbuf();
  return s.str();
}

std::vector<Reading> parse(const std::string& text) {
  std::istringstream in(text);
  return parse_readings_csv(in, "paper-example.csv");
}

TEST(ReadingsCsvBom, ByteOrderMarkGivesTheSameReadingsAndCalibration) {
  const std::string plain = paper_example_text();
  ASSERT_FALSE(plain.empty());
  const std::vector<Reading> a = parse(plain);
  const std::vector<Reading> b = parse("\xEF\xBB\xBF" + plain);
  ASSERT_EQ(a.size(), b.size());
  for (std::size_t i = 0; i < a.size(); ++i) {
    EXPECT_EQ(a[i].axis_under_test, b[i].axis_under_test) << "row " << i;
    EXPECT_EQ(a[i].angle_deg, b[i].angle_deg) << "row " << i;
    EXPECT_EQ(a[i].output, b[i].output) << "row " << i;
    EXPECT_EQ(a[i].source_line, b[i].source_line) << "row " << i;
  }
  const std::vector<Position> pa = group_positions(a), pb = group_positions(b);
  EXPECT_EQ(pa.size(), 108u);  // 3 axes x 36 angles, not 540 orientations of their own
  EXPECT_EQ(pb.size(), 108u);
  const nlohmann::json ca = to_json(calibrate(pa, Method::all));
  const nlohmann::json cb = to_json(calibrate(pb, Method::all));
  EXPECT_EQ(ca, cb);
  for (const char* axis : {"X", "Y", "Z"}) {
    EXPECT_TRUE(cb["axes"][axis].contains("paper")) << axis;
    EXPECT_TRUE(cb["axes"][axis].contains("tumble")) << axis;
  }
}

TEST(ReadingsCsvBom, OnlyALeadingMarkIsSkipped) {
  // A mark anywhere else is data: here a cell that is not a number, named by line and column.
  try {
    parse(
        "axis,angle_deg,u_x\nX,0,\xEF\xBB\xBF"
        "1.0\n");
    ADD_FAILURE() << "no error";
  } catch (const InputError& e) {
    EXPECT_EQ(e.line(), 2u);
    EXPECT_EQ(e.column(), 3u);
  }
}

}  // namespace
}  // namespace calbench::calibration
