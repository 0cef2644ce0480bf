// Compact JSON text pretty-printed and walked for its numbers without a tree: the same text
// and the same numbers as nlohmann's tree gives.
#include <gtest/gtest.h>

#include <cstdint>
#include <fstream>
#include <limits>
#include <nlohmann/json.hpp>
#include <sstream>
#include <utility>
#include <vector>

#include "calbench/jsonio/text.hpp"

namespace {

using nlohmann::json;

std::string indented(std::string_view compact, int indent = 2) {
  std::ostringstream out;
  calbench::jsonio::write_indented(out, compact, indent);
  return std::move(out).str();
}

json legacy_calibration() {
  std::ifstream in(CALBENCH_SOURCE_DIR "/tests/daemon/data/legacy-run/calibration.json");
  EXPECT_TRUE(in) << "tests/daemon/data/legacy-run/calibration.json";
  return json::parse(in);
}

// Every number of a tree with its pointer, as the report's annex lists them.
void flatten(const json& j, const std::string& pointer,
             std::vector<std::pair<std::string, double>>& out) {
  if (j.is_object()) {
    for (const auto& [key, value] : j.items()) flatten(value, pointer + "/" + key, out);
  } else if (j.is_array()) {
    for (std::size_t i = 0; i < j.size(); ++i)
      flatten(j[i], pointer + "/" + std::to_string(i), out);
  } else if (j.is_number()) {
    out.emplace_back(pointer, j.get<double>());
  }
}

std::vector<std::pair<std::string, double>> walked(std::string_view text) {
  std::vector<std::pair<std::string, double>> out;
  calbench::jsonio::for_each_number(
      text, [&](const std::string& pointer, double v) { out.emplace_back(pointer, v); });
  return out;
}

// Numbers in every form dump() writes them, strings holding the characters of the structure,
// escapes, empty and nested containers, a key that needs escaping.
json awkward_document() {
  return json{
      {"unsigned", {0u, 1u, 42u, std::numeric_limits<std::uint64_t>::max()}},
      {"signed", {-1, -42, std::numeric_limits<std::int64_t>::min()}},
      {"float",
       {0.0, -0.0, 1.0, -1.5, 0.1, 1e-5, 0.0001, 123456789.125, 1.2345678901234567e17, 1e300,
        -1.7976931348623157e308, 5e-324, std::numeric_limits<double>::quiet_NaN(),
        std::numeric_limits<double>::infinity()}},
      {"strings",
       {"", "{", "}", "[", "]", ",", ":", "a, b: {c} [d]", "\"quoted\"", "back\\slash",
        std::string("control \x01 and \x1f"), "tab\t new\nline", "\\\"", "caf\xc3\xa9",
        "\"}, {\"x\": [1, 2]"}},
      {"empty", {{"object", json::object()}, {"array", json::array()}, {"string", ""}}},
      {"nested",
       {{"a", {{"b", {{"c", json::array({json::array(), json::object(), json::array({1, 2})})}}}}},
        {"list", {json::object(), {{"k", json::array({json::object({{"z", nullptr}})})}}}}}},
      {"literals", {true, false, nullptr}},
      {"key \"with\" {braces}, commas: and \\ escapes", 1},
      {"a/b~c", {{"~", 2.5}}},
  };
}

TEST(WriteIndented, GivesWhatDumpOfTheParsedTreeGives) {
  const json doc = awkward_document();
  const std::string compact = doc.dump();
  EXPECT_EQ(indented(compact), json::parse(compact).dump(2));
  EXPECT_EQ(indented(compact, 4), json::parse(compact).dump(4));
  EXPECT_EQ(indented(compact, 0), json::parse(compact).dump(0));
  EXPECT_EQ(indented(compact, -1), compact);
  // Each part on its own, so that a failure names the part.
  for (const auto& [key, value] : doc.items()) {
    const std::string part = value.dump();
    EXPECT_EQ(indented(part), json::parse(part).dump(2)) << key;
  }
}

TEST(WriteIndented, LaysOutScalarsAndEmptyContainersAtTheTop) {
  for (const char* text : {"{}", "[]", "1", "-0.0", "\"x\"", "null", "true", "[[]]", "{\"a\":{}}",
                           "[{},[],[{}]]", "{\"\":\"\"}"})
    EXPECT_EQ(indented(text), json::parse(text).dump(2)) << text;
  EXPECT_EQ(indented(R"({"a":[1,{"b":2}],"c":{}})"),
            "{\n  \"a\": [\n    1,\n    {\n      \"b\": 2\n    }\n  ],\n  \"c\": {}\n}");
}

TEST(WriteIndented, TheLegacyCalibrationAsTheDaemonWritesIt) {
  const json calibration = legacy_calibration();
  ASSERT_GT(calibration.dump().size(), 10000u);
  EXPECT_EQ(indented(calibration.dump()), calibration.dump(2));
}

TEST(WriteIndented, SkipsWhitespaceBetweenTokens) {
  const std::string spaced = " { \"a\" :\n[ 1 ,\t2 ] , \"b\" : { } }\r\n";
  EXPECT_EQ(indented(spaced), json::parse(spaced).dump(2));
}

TEST(WriteIndented, MalformedTextThrows) {
  const std::string good = awkward_document().dump();
  const std::vector<std::string> malformed{"",
                                           "   ",
                                           "{",
                                           "[",
                                           "}",
                                           "]",
                                           "[1,2",
                                           "[1,2,]",
                                           "[1 2]",
                                           "{\"a\":1",
                                           "{\"a\":}",
                                           "{\"a\"1}",
                                           "{\"a\":1,}",
                                           "{1:2}",
                                           "{\"a\":1]",
                                           "[1}",
                                           "\"abc",
                                           "\"a\\",
                                           "\"\\x\"",
                                           "\"\\u12\"",
                                           "\"a\nb\"",
                                           "tru",
                                           "nul",
                                           "-",
                                           "1.",
                                           "1e",
                                           "01",
                                           "1 2",
                                           "{}}",
                                           "[]]",
                                           "@",
                                           good.substr(0, good.size() - 1),
                                           good.substr(0, good.size() / 2),
                                           good + "}"};
  for (const std::string& bad : malformed) {
    EXPECT_THROW(indented(bad), std::runtime_error) << bad;
    EXPECT_FALSE(json::accept(bad)) << bad;  // malformed indeed
  }
  try {
    indented("[1,2");
    FAIL();
  } catch (const std::runtime_error& e) {
    EXPECT_NE(std::string(e.what()).find("byte 4"), std::string::npos) << e.what();
  }
}

TEST(ForEachNumber, SameNumbersAndPointersAsAFlattenOfTheTree) {
  const json calibration = legacy_calibration();
  std::vector<std::pair<std::string, double>> expected;
  flatten(calibration, "", expected);
  ASSERT_GT(expected.size(), 500u);
  const auto got = walked(calibration.dump());
  ASSERT_EQ(got.size(), expected.size());
  for (std::size_t i = 0; i < got.size(); ++i) {
    EXPECT_EQ(got[i].first, expected[i].first) << i;
    EXPECT_EQ(got[i].second, expected[i].second) << got[i].first;
  }
  // The pretty text has the same numbers in the same order.
  EXPECT_EQ(walked(calibration.dump(2)), got);

  // Through the text: dump() writes NaN and infinity as null, which is no number.
  const json doc = json::parse(awkward_document().dump());
  expected.clear();
  flatten(doc, "", expected);
  const auto awkward = walked(doc.dump());
  ASSERT_EQ(awkward.size(), expected.size());
  for (std::size_t i = 0; i < awkward.size(); ++i) EXPECT_EQ(awkward[i], expected[i]) << i;
}

TEST(ForEachNumber, PointersOfNestedArraysAndUnescapedKeys) {
  const auto got = walked(R"({"a":[[1,[2,3]],{"b":4}],"c\"d":5,"e/f~g":-6.5,"h":[null,"7",8]})");
  const std::vector<std::pair<std::string, double>> expected{
      {"/a/0/0", 1}, {"/a/0/1/0", 2},  {"/a/0/1/1", 3}, {"/a/1/b", 4},
      {"/c\"d", 5},  {"/e/f~g", -6.5}, {"/h/2", 8}};
  EXPECT_EQ(got, expected);
  EXPECT_EQ(walked("12"), (std::vector<std::pair<std::string, double>>{{"", 12}}));
  EXPECT_TRUE(walked("[[],{},\"1\"]").empty());
}

TEST(ForEachNumber, MalformedTextThrows) {
  for (const char* bad : {"", "[1,2", "{\"a\":1", "[1,2]]", "{\"a\" 1}", "[1,]"})
    EXPECT_THROW(walked(bad), std::runtime_error) << bad;
}

}  // namespace
