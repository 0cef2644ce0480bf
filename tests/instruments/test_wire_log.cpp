// The wire log keeps a bounded ring in memory and streams to a size-rotated file: a daemon that
// runs for months keeps flat memory and flat cost per entry, and its disk use is bounded.
#include <gtest/gtest.h>
#include <sys/stat.h>

#include <filesystem>
#include <fstream>
#include <string>
#include <vector>

#include "calbench/instruments/wire_log.hpp"

namespace ci = calbench::instruments;
namespace fs = std::filesystem;

namespace {

fs::path fresh_dir(const std::string& name) {
  const fs::path dir =
      fs::temp_directory_path() / ("calbench-wire-log-" + name + "-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  return dir;
}

std::vector<std::string> lines_of(const fs::path& p) {
  std::ifstream in(p);
  std::vector<std::string> lines;
  for (std::string line; std::getline(in, line);) lines.push_back(line);
  return lines;
}

ci::WireLogEntry entry(int k) {
  return {std::chrono::system_clock::time_point(std::chrono::seconds(1'800'000'000 + k)), "dmm-x",
          ci::WireDirection::sent, "MEAS? " + std::to_string(k)};
}

// The number in "... dmm-x > MEAS? 123".
int number_of(const std::string& line) { return std::stoi(line.substr(line.rfind(' ') + 1)); }

}  // namespace

TEST(WireLog, KeepsAtMostItsCapacityNewestFirstOut) {
  ci::WireLog log(100);
  for (int k = 0; k < 100000; ++k) log.record("dmm-x", ci::WireDirection::sent, std::to_string(k));
  const auto kept = log.entries();
  ASSERT_EQ(kept.size(), 100u);
  EXPECT_EQ(log.dropped(), 99900u);
  for (std::size_t k = 0; k < kept.size(); ++k) EXPECT_EQ(kept[k].text, std::to_string(99900 + k));
  EXPECT_EQ(log.take().size(), 100u);
  EXPECT_TRUE(log.entries().empty());
  log.record("dmm-x", ci::WireDirection::received, "after");
  ASSERT_EQ(log.entries().size(), 1u);
  EXPECT_EQ(log.entries()[0].text, "after");
}

TEST(WireLog, CapacityZeroKeepsNothingButTheSinkSeesEverything) {
  ci::WireLog log(0);
  std::size_t seen = 0;
  log.set_sink([&](const ci::WireLogEntry&) { ++seen; });
  for (int k = 0; k < 50000; ++k) log.record("sweep", ci::WireDirection::sent, "x");
  EXPECT_TRUE(log.entries().empty());
  EXPECT_EQ(seen, 50000u);
  EXPECT_EQ(log.dropped(), 50000u);
}

TEST(WireLogFile, AppendsFormattedLinesWithMode0640) {
  const fs::path dir = fresh_dir("append");
  {
    ci::WireLogFile file(dir / "wire.log");
    file.write(entry(1));
  }
  {
    ci::WireLogFile file(dir / "wire.log");  // a restarted daemon appends
    file.write(entry(2));
    EXPECT_EQ(file.write_errors(), 0u);
  }
  const auto lines = lines_of(dir / "wire.log");
  ASSERT_EQ(lines.size(), 2u);
  EXPECT_EQ(lines[0], ci::format(entry(1)));
  EXPECT_EQ(lines[1], "2027-01-15T08:00:02.000000Z dmm-x > MEAS? 2");
  struct stat st {};
  ASSERT_EQ(::stat((dir / "wire.log").c_str(), &st), 0);
  EXPECT_EQ(st.st_mode & 0777, 0640u);
  fs::remove_all(dir);
}

TEST(WireLogFile, RotatesBySizeAndKeepsAtMostItsFiles) {
  const fs::path dir = fresh_dir("rotate");
  const std::uintmax_t max_bytes = 4096;
  const std::size_t line_bytes = ci::format(entry(0)).size() + 1;
  {
    ci::WireLogFile file(dir / "wire.log", max_bytes, 3);
    for (int k = 0; k < 2000; ++k) file.write(entry(k));
    EXPECT_EQ(file.write_errors(), 0u);
  }
  ASSERT_TRUE(fs::exists(dir / "wire.log"));
  ASSERT_TRUE(fs::exists(dir / "wire.log.1"));
  ASSERT_TRUE(fs::exists(dir / "wire.log.2"));
  EXPECT_FALSE(fs::exists(dir / "wire.log.3"));
  for (const char* name : {"wire.log", "wire.log.1", "wire.log.2"})
    EXPECT_LE(fs::file_size(dir / name), max_bytes) << name;
  // Oldest file first, the lines run on without a gap up to the newest entry.
  std::vector<std::string> all;
  for (const char* name : {"wire.log.2", "wire.log.1", "wire.log"})
    for (auto& l : lines_of(dir / name)) all.push_back(l);
  ASSERT_FALSE(all.empty());
  EXPECT_EQ(number_of(all.back()), 1999);
  for (std::size_t k = 1; k < all.size(); ++k)
    ASSERT_EQ(number_of(all[k]), number_of(all[k - 1]) + 1);
  // Full files hold as many whole lines as fit: the three files keep the newest ~3 x 4 KiB.
  const std::size_t per_file = max_bytes / line_bytes;
  EXPECT_GE(all.size(), 2 * per_file + 1);
  EXPECT_LE(all.size(), 3 * per_file);
  fs::remove_all(dir);
}

TEST(WireLogFile, RefusesAnUnopenablePath) {
  EXPECT_THROW(ci::WireLogFile("/nonexistent-calbench-dir/wire.log"), std::system_error);
}
