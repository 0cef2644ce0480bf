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
