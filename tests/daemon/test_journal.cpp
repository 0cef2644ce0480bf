#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>

#include "calbench/records/journal.hpp"

namespace calbench::records {
namespace {

namespace fs = std::filesystem;

class JournalTest : public ::testing::Test {
 protected:
  fs::path path =
      fs::temp_directory_path() / ("calbench-journal-" + std::to_string(::getpid()) + ".jsonl");
  void TearDown() override { fs::remove(path); }

  static Record reading(std::size_t position) {
    Reading r;
    r.position = position;
    r.channels[0] = ChannelSamples{"dmm-x", {1.0}, 0};
    return {r, ""};
  }
};

TEST_F(JournalTest, RecordsAreAppendedOnePerLineEachWithItsTime) {
  {
    JournalWriter j(path);
    j.append({Start{"r", 1.0, 2, "", std::nullopt}, ""});
    j.append(reading(0));
  }
  {
    JournalWriter j(path);  // reopening appends
    j.append({End{"completed", ""}, ""});
  }
  const auto c = read_journal(path);
  ASSERT_EQ(c.records.size(), 3u);
  ASSERT_TRUE(c.records[1].get<Reading>());
  EXPECT_EQ(c.records[1].get<Reading>()->position, 0u);
  ASSERT_TRUE(c.records[2].get<End>());
  EXPECT_EQ(c.records[2].get<End>()->state, "completed");
  EXPECT_EQ(c.records[2].time.size(), std::string("2026-12-14T04:27:30.123456Z").size());
  EXPECT_FALSE(c.torn_tail);
}

// The engine journals a sweep's calibration from its text (never a tree): the line must be
// the one the record itself makes, and read back as the same calibration.
TEST_F(JournalTest, ASweepCompleteFromCalibrationTextIsTheLineTheRecordMakes) {
  const nlohmann::json calibration = {
      {"axes",
       {{"X", {{"tumble", {{"residuals", {{{"angle_deg", 0.0}, {"residual_v", 1e-5}}}}}}}}}},
      {"partial", true},
      {"schema", "calbench.calibration/1"}};
  const std::string time = "2026-12-15T19:00:00.000000Z";
  {
    JournalWriter j(path);
    j.append_sweep_complete(SweepComplete{2, 36, 71, nullptr, std::nullopt}, calibration.dump());
    j.append_sweep_complete(SweepComplete{3, 72, 107, nullptr, "fewer than 4 positions"}, "");
    j.append({SweepComplete{2, 36, 71, calibration, std::nullopt}, time});
  }
  const auto c = read_journal(path);
  ASSERT_EQ(c.records.size(), 3u);
  const auto* first = c.records[0].get<SweepComplete>();
  ASSERT_TRUE(first);
  EXPECT_EQ(first->step, 2u);
  EXPECT_EQ(first->first_position, 36u);
  EXPECT_EQ(first->last_position, 71u);
  EXPECT_EQ(first->calibration, calibration);
  EXPECT_FALSE(first->not_computed);
  const auto* second = c.records[1].get<SweepComplete>();
  ASSERT_TRUE(second);
  EXPECT_TRUE(second->calibration.is_null());
  EXPECT_EQ(second->not_computed, "fewer than 4 positions");
  // Byte for byte the line of the record with its tree, but for the time.
  std::ifstream in(path);
  std::string spliced, from_tree;
  std::getline(in, spliced);
  std::getline(in, from_tree);
  std::getline(in, from_tree);
  const Record expected{SweepComplete{2, 36, 71, calibration, std::nullopt}, c.records[0].time};
  EXPECT_EQ(expected, c.records[0]);
  EXPECT_EQ(from_tree, to_line(c.records[2]));
  EXPECT_EQ(spliced, to_line(c.records[0]));
}

TEST_F(JournalTest, ATornLastLineIsDetectedDroppedAndCutBeforeTheNextRecord) {
  {
    JournalWriter j(path);
    j.append(reading(0));
  }
  {
    std::ofstream torn(path, std::ios::app);
    torn << R"({"type":"reading","posit)";  // the process died here
  }
  auto c = read_journal(path);
  EXPECT_TRUE(c.torn_tail);
  ASSERT_EQ(c.records.size(), 1u);
  {
    JournalWriter j(path);
    j.append(reading(1));
  }
  c = read_journal(path);
  EXPECT_FALSE(c.torn_tail);
  ASSERT_EQ(c.records.size(), 2u);
  EXPECT_EQ(c.records[1].get<Reading>()->position, 1u);
}

TEST_F(JournalTest, DamageInTheMiddleIsAnErrorNamingTheLine) {
  std::ofstream(path)
      << "{\"type\":\"start\"}\nnot json\n{\"type\":\"end\",\"state\":\"failed\"}\n";
  try {
    read_journal(path);
    FAIL();
  } catch (const JournalError& e) {
    EXPECT_NE(std::string(e.what()).find(":2: not a JSON record"), std::string::npos) << e.what();
    EXPECT_EQ(e.line(), 2u);
  }
}

TEST_F(JournalTest, ARecordOfTheWrongShapeIsAnErrorNamingTheRecordAndThePointer) {
  std::ofstream(path)
      << "{\"type\":\"start\"}\n\n{\"type\":\"reading\",\"step\":0,\"position\":-1}\n";
  try {
    read_journal(path);
    FAIL();
  } catch (const JournalError& e) {
    EXPECT_NE(std::string(e.what()).find("journal-"), std::string::npos) << e.what();
    EXPECT_NE(std::string(e.what()).find(": record 2 (line 3): /position: expected a whole number"),
              std::string::npos)
        << e.what();
  }
}

}  // namespace
}  // namespace calbench::records
