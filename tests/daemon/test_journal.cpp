#include <gtest/gtest.h>
#include <unistd.h>

#include <fstream>

#include "engine/journal.hpp"

namespace calbench::daemon {
namespace {

namespace fs = std::filesystem;

class JournalTest : public ::testing::Test {
 protected:
  fs::path path =
      fs::temp_directory_path() / ("calbench-journal-" + std::to_string(::getpid()) + ".jsonl");
  void TearDown() override { fs::remove(path); }
};

TEST_F(JournalTest, RecordsAreAppendedOnePerLine) {
  {
    Journal j(path);
    j.append({{"type", "start"}});
    j.append({{"type", "reading"}, {"position", 0}});
  }
  {
    Journal j(path);  // reopening appends
    j.append({{"type", "end"}});
  }
  const auto c = read_journal(path);
  ASSERT_EQ(c.records.size(), 3u);
  EXPECT_EQ(c.records[1]["position"], 0);
  EXPECT_EQ(c.records[2]["type"], "end");
  EXPECT_FALSE(c.torn_tail);
}

TEST_F(JournalTest, ATornLastLineIsDetectedDroppedAndCutBeforeTheNextRecord) {
  {
    Journal j(path);
    j.append({{"type", "reading"}, {"position", 0}});
  }
  {
    std::ofstream torn(path, std::ios::app);
    torn << R"({"type":"reading","posit)";  // the process died here
  }
  auto c = read_journal(path);
  EXPECT_TRUE(c.torn_tail);
  ASSERT_EQ(c.records.size(), 1u);
  {
    Journal j(path);
    j.append({{"type", "reading"}, {"position", 1}});
  }
  c = read_journal(path);
  EXPECT_FALSE(c.torn_tail);
  ASSERT_EQ(c.records.size(), 2u);
  EXPECT_EQ(c.records[1]["position"], 1);
}

TEST_F(JournalTest, DamageInTheMiddleIsAnErrorNamingTheLine) {
  std::ofstream(path) << "{\"type\":\"start\"}\nnot json\n{\"type\":\"end\"}\n";
  try {
    read_journal(path);
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find(":2:"), std::string::npos) << e.what();
  }
}

}  // namespace
}  // namespace calbench::daemon
