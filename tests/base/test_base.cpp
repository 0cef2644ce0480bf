#include <gtest/gtest.h>
#include <signal.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <stdexcept>
#include <system_error>

#include "calbench/base/child_process.hpp"
#include "calbench/base/enum_names.hpp"
#include "calbench/base/files.hpp"
#include "calbench/base/percent_escapes.hpp"
#include "calbench/base/time_text.hpp"

namespace fs = std::filesystem;
using namespace calbench::base;
using namespace std::chrono_literals;

namespace {

enum class Colour { red, dark_green, blue };
constexpr EnumName<Colour> colour_names[] = {{Colour::red, "red"},
                                             {Colour::dark_green, "dark-green"}};

class TempDir : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("calbench-base-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::remove_all(dir_);
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }
  fs::path dir_;
};

}  // namespace

TEST(EnumNames, EveryRowReadsBothWays) {
  static_assert(name_in(colour_names, Colour::dark_green) == "dark-green");
  for (const auto& row : colour_names) {
    EXPECT_EQ(name_in(colour_names, row.value), row.name);
    EXPECT_EQ(value_in(colour_names, row.name), row.value);
  }
}

TEST(EnumNames, WhatTheTableDoesNotHoldIsSaidSo) {
  EXPECT_EQ(name_in(colour_names, Colour::blue), "?");
  EXPECT_EQ(value_in(colour_names, "blue"), std::nullopt);
  EXPECT_EQ(value_in(colour_names, "Red"), std::nullopt);  // case matters
  EXPECT_EQ(value_in(colour_names, ""), std::nullopt);
}

TEST(EnumNames, AVariantsAlternativesAreFoundByType) {
  using V = std::variant<int, double, Colour>;
  static_assert(index_in_variant<V, int>() == 0);
  static_assert(index_in_variant<V, Colour>() == 2);
}

TEST_F(TempDir, ReadFileGivesTheBytesOrNothing) {
  const std::string bytes("a\0b\r\n\xff", 6);
  std::ofstream(dir_ / "f", std::ios::binary) << bytes;
  EXPECT_EQ(read_file(dir_ / "f"), bytes);
  EXPECT_EQ(read_file(dir_ / "missing"), std::nullopt);
}

TEST_F(TempDir, AnAtomicWriteReplacesTheFileAndLeavesNoTemporary) {
  const fs::path path = dir_ / "out.json";
  write_file_atomically(path, "old\n");
  write_file_atomically(path, std::string_view("new\n"));
  EXPECT_EQ(read_file(path), "new\n");
  write_file_atomically(path, [](std::ostream& out) { out << std::string(200000, 'x'); });
  EXPECT_EQ(read_file(path), std::string(200000, 'x'));
  EXPECT_EQ(std::distance(fs::directory_iterator(dir_), fs::directory_iterator()), 1);
}

TEST_F(TempDir, AFailedAtomicWriteKeepsTheOldFile) {
  const fs::path path = dir_ / "out.json";
  write_file_atomically(path, "old\n");
  EXPECT_THROW(write_file_atomically(path,
                                     [](std::ostream& out) {
                                       out << "half";
                                       throw std::logic_error("the writer failed");
                                     }),
               std::logic_error);
  EXPECT_EQ(read_file(path), "old\n");
  EXPECT_FALSE(fs::exists(path.string() + ".tmp"));
  // The disk fails: the temporary is /dev/full.
  fs::create_symlink("/dev/full", path.string() + ".tmp");
  EXPECT_THROW(write_file_atomically(path, std::string(100000, 'y')), std::system_error);
  EXPECT_EQ(read_file(path), "old\n");
  EXPECT_FALSE(fs::exists(fs::symlink_status(path.string() + ".tmp")));
  EXPECT_THROW(write_file_atomically(dir_ / "no-such-dir" / "f", "x"), std::system_error);
}

TEST(PercentEscapes, TwoHexDigitsAreAByteAnythingElseStaysAsItIs) {
  EXPECT_EQ(calbench::percent_decoded("pass%77ord"), "password");
  EXPECT_EQ(calbench::percent_decoded("%50%41ss%2f%2F"), "PAss//");
  EXPECT_EQ(calbench::percent_decoded("a%20b%00c"), std::string("a b\0c", 5));
  EXPECT_EQ(calbench::percent_decoded("100%"), "100%");
  EXPECT_EQ(calbench::percent_decoded("%4"), "%4");
  EXPECT_EQ(calbench::percent_decoded("%zz%-1%+1% 1"), "%zz%-1%+1% 1");
  EXPECT_EQ(calbench::percent_decoded("%%41"), "%A");
  EXPECT_EQ(calbench::percent_decoded(""), "");
}

TEST(TimeText, IsoUtcToTheSecondOrItsFraction) {
  const auto when = std::chrono::system_clock::time_point(std::chrono::seconds(1798113955)) +
                    std::chrono::microseconds(123456);
  EXPECT_EQ(iso_utc(when), "2026-12-24T12:05:55Z");
  EXPECT_EQ(iso_utc(when, 6), "2026-12-24T12:05:55.123456Z");
  EXPECT_EQ(iso_utc(when, 3), "2026-12-24T12:05:55.123Z");  // truncated, not rounded
  EXPECT_EQ(iso_utc(std::chrono::system_clock::time_point{}, 6), "1970-01-01T00:00:00.000000Z");
}

TEST(TimeText, SecondsAsPeopleReadThem) {
  EXPECT_EQ(seconds_text(0.05), "0.05 s");
  EXPECT_EQ(seconds_text(0.5), "0.5 s");
  EXPECT_EQ(seconds_text(12.25), "12.2 s");
  EXPECT_EQ(seconds_text(99.4), "99.4 s");
  EXPECT_EQ(seconds_text(600), "600 s");
  EXPECT_EQ(seconds_text(2059.4), "2059 s");
  EXPECT_EQ(seconds_text(std::chrono::milliseconds(1500)), "1.5 s");
}

TEST(ChildProcess, ReadsLinesOfItsStdoutAndStopsItByItsPid) {
  ChildProcess child({"/bin/sh", "-c", "echo first; echo second; exec sleep 30"});
  EXPECT_GT(child.pid(), 0);
  EXPECT_EQ(child.read_line(5s), "first");
  EXPECT_EQ(child.read_line(5s), "second");
  EXPECT_EQ(child.read_line(50ms), std::nullopt);
  EXPECT_TRUE(child.running());
  const int status = child.stop();
  EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGTERM) << status;
  EXPECT_FALSE(child.running());
  EXPECT_EQ(child.stop(), status);
}

TEST(ChildProcess, AChildThatIgnoresSigtermIsKilledAfterTheGrace) {
  ChildProcess child({"/bin/sh", "-c", "trap '' TERM; echo ready; while :; do sleep 1; done"});
  ASSERT_EQ(child.read_line(5s), "ready");
  const int status = child.stop(200ms);
  EXPECT_TRUE(WIFSIGNALED(status) && WTERMSIG(status) == SIGKILL) << status;
}

TEST_F(TempDir, AChildWithALogFileWritesItsOutputThere) {
  ChildProcess child("/bin/sh", {"-c", "echo out; echo err >&2"}, dir_ / "child.log");
  while (child.running()) ::usleep(10000);
  EXPECT_EQ(child.stop(), 0);
  EXPECT_EQ(read_file(dir_ / "child.log"), "out\nerr\n");
  EXPECT_EQ(child.read_line(10ms), std::nullopt);
}

TEST(ChildProcess, AProgramThatDoesNotExistIsAnError) {
  EXPECT_THROW(ChildProcess({"/no/such/program"}), std::runtime_error);
  EXPECT_THROW(ChildProcess("/no/such/program", {}, "/dev/null"), std::runtime_error);
}
