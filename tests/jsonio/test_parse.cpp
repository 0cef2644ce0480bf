// The bounded JSON parser every external input goes through: depth limit, number overflow,
// positions and pointers, and the same documents as nlohmann's own parser otherwise.
#include <gtest/gtest.h>

#include <sstream>

#include "calbench/jsonio/parse.hpp"

namespace {

using calbench::jsonio::JsonInputError;
using calbench::jsonio::max_depth;
using nlohmann::json;

std::string nested_arrays(int depth) { return std::string(depth, '[') + std::string(depth, ']'); }

JsonInputError error_of(std::string_view text) {
  try {
    [[maybe_unused]] const json j = calbench::jsonio::parse(text);
  } catch (const JsonInputError& e) {
    return e;
  }
  ADD_FAILURE() << "parsed: " << text.substr(0, 80);
  throw std::runtime_error("no error");
}

TEST(BoundedParse, SameDocumentsAsNlohmann) {
  const std::string text =
      R"({"a": [1, -2, 3.5, 1e300, "x\"[{", true, null, {"b": {}}], "c": 18446744073709551615})";
  EXPECT_EQ(calbench::jsonio::parse(text), json::parse(text));
  std::istringstream in(text);
  EXPECT_EQ(calbench::jsonio::parse(in), json::parse(text));
  const auto ordered = calbench::jsonio::parse_ordered(R"({"z": 1, "a": 2})");
  EXPECT_EQ(ordered.begin().key(), "z");  // the file's order, for files written back
}

TEST(BoundedParse, MembersKeepsOnlyTheListedKeysOfEachDepth) {
  const std::string text =
      R"({"axes": {"X": {"tumble": {"bias_v": 0.5, "residuals": [1], "uncertainty": {"bias_v": 1e-4}},)"
      R"( "paper": {"additive_v": 8.6, "uncertainty_budget": {"rows": [1, 2]}}, "positions": 36},)"
      R"( "Y": {"tumble": {"bias_v": 0.4}}}, "matrix": {"offset_x_v": 1}, "partial": true,)"
      R"( "list": [{"a": 1, "b": 2}]})";
  const std::vector<std::vector<std::string_view>> kept = {{"axes", "partial", "list"},
                                                           {},
                                                           {"tumble", "paper", "a"},
                                                           {"bias_v", "additive_v", "uncertainty"}};
  const json expected = json::parse(
      R"({"axes": {"X": {"tumble": {"bias_v": 0.5, "uncertainty": {"bias_v": 1e-4}},)"
      R"( "paper": {"additive_v": 8.6}}, "Y": {"tumble": {"bias_v": 0.4}}}, "partial": true,)"
      R"( "list": [{"a": 1}]})");
  EXPECT_EQ(calbench::jsonio::parse_members(text, kept), expected);
  EXPECT_EQ(calbench::jsonio::parse_members(text, {}), json::parse(text));

  // The limits and the located errors are parse's, inside a left-out member too.
  const std::string deep = "{\"matrix\": " + nested_arrays(max_depth + 1) + "}";
  try {
    [[maybe_unused]] const json j = calbench::jsonio::parse_members(deep, kept);
    ADD_FAILURE() << "parsed";
  } catch (const JsonInputError& e) {
    EXPECT_TRUE(e.too_deep());
    EXPECT_EQ(e.located(), error_of(deep).located());
  }
}

TEST(BoundedParse, WithoutAMemberLeavesItOutAtAnyDepthAndKeepsTheLimits) {
  const std::string text =
      R"({"residuals": [1, 2], "axes": {"X": {"tumble": {"bias_v": 0.5, "residuals": [{"a": [3]}]},)"
      R"( "note": "residuals"}}, "list": [{"residuals": {}}, 4]})";
  json expected = json::parse(text);
  expected.erase("residuals");
  expected["axes"]["X"]["tumble"].erase("residuals");
  expected["list"][0].erase("residuals");
  EXPECT_EQ(calbench::jsonio::parse_without_member(text, "residuals"), expected);
  EXPECT_EQ(calbench::jsonio::parse_without_member(text, "absent"), json::parse(text));

  // The limits and the located errors are parse's, inside a left-out member too.
  const std::string deep = "{\"residuals\": " + nested_arrays(max_depth + 1) + "}";
  try {
    [[maybe_unused]] const json j = calbench::jsonio::parse_without_member(deep, "residuals");
    ADD_FAILURE() << "parsed";
  } catch (const JsonInputError& e) {
    EXPECT_TRUE(e.too_deep());
    EXPECT_EQ(e.located(), error_of(deep).located());
  }
  try {
    [[maybe_unused]] const json j =
        calbench::jsonio::parse_without_member("{\"a\": 1,\n \"residuals\": [1e400]}", "residuals");
    ADD_FAILURE() << "parsed";
  } catch (const JsonInputError& e) {
    EXPECT_TRUE(e.number_overflow());
    EXPECT_EQ(e.line(), 2u);
  }
  EXPECT_THROW((void)calbench::jsonio::parse_without_member(R"({"residuals": [1,)", "residuals"),
               JsonInputError);
}

TEST(BoundedParse, NestingUpToTheLimitIsAccepted) {
  const json j = calbench::jsonio::parse(nested_arrays(max_depth));
  int depth = 0;
  for (const json* p = &j; p->is_array(); p = p->empty() ? nullptr : &(*p)[0]) {
    ++depth;
    if (p->empty()) break;
  }
  EXPECT_EQ(depth, 64);
}

TEST(BoundedParse, NestingBeyondTheLimitIsRefusedWithPositionAndPointer) {
  const JsonInputError e = error_of(nested_arrays(max_depth + 1));
  EXPECT_TRUE(e.too_deep());
  EXPECT_EQ(e.reason(), "nesting deeper than 64 levels");
  EXPECT_EQ(e.line(), 1u);
  EXPECT_EQ(e.column(), 65u);              // the 65th '['
  EXPECT_EQ(e.pointer().size(), 64u * 2);  // "/0" 64 times
  EXPECT_EQ(e.located(), "1:65: nesting deeper than 64 levels");

  // Under a key, on a later line; brackets inside strings are not nesting.
  const std::string text = "{\"ok\": \"[[[[[[\",\n \"user\": {\"x\": " + nested_arrays(80) + "}}";
  const JsonInputError f = error_of(text);
  EXPECT_TRUE(f.too_deep());
  EXPECT_EQ(f.line(), 2u);
  EXPECT_EQ(f.column(), 15u + 63u);  // 2 objects + 62 arrays open before the refused one
  EXPECT_EQ(f.pointer().rfind("/user/x/0/0/", 0), 0u) << f.pointer();
}

TEST(BoundedParse, HostileNestingIsRefusedNotACrash) {
  // Deep enough that a recursive parser, serializer or destructor would overflow the stack.
  const std::string text = std::string(1'000'000, '[');
  const JsonInputError e = error_of(text);
  EXPECT_TRUE(e.too_deep());
  EXPECT_EQ(e.column(), 65u);
  const std::string objects = [] {
    std::string s;
    for (int i = 0; i < 200'000; ++i) s += "{\"a\":";
    return s;
  }();
  EXPECT_TRUE(error_of(objects).too_deep());
}

TEST(BoundedParse, NumberOverflowIsAParseErrorWithPointer) {
  const JsonInputError e = error_of("{\"schema\": 1e400}");
  EXPECT_TRUE(e.number_overflow());
  EXPECT_EQ(e.pointer(), "/schema");
  EXPECT_EQ(e.reason(), "number overflow parsing '1e400'");
  EXPECT_EQ(e.line(), 1u);
  EXPECT_EQ(e.located(), "1:12: number overflow parsing '1e400'");  // where the number begins
  EXPECT_EQ(error_of("[0, [1, -1e999]]").pointer(), "/1/1");
  EXPECT_EQ(error_of("{\"a/b\": {\"c~\": 1e400}}").pointer(), "/a~1b/c~0");
  // Code that catches nlohmann's parse_error sees it too (nlohmann throws out_of_range here).
  EXPECT_THROW([] { [[maybe_unused]] const json j = calbench::jsonio::parse("[1e400]"); }(),
               json::parse_error);
  EXPECT_THROW([] { [[maybe_unused]] const json j = json::parse("[1e400]"); }(),
               json::out_of_range);
}

TEST(BoundedParse, SyntaxErrorsKeepNlohmannsPositionAndReason) {
  const std::string text = "{\n  \"schema\": ,\n}";
  const JsonInputError e = error_of(text);
  std::size_t byte = 0;
  std::string what;
  try {
    [[maybe_unused]] const json j = json::parse(text);
  } catch (const json::parse_error& n) {
    byte = n.byte;
    what = n.what();
  }
  EXPECT_EQ(e.byte, byte);
  EXPECT_EQ(std::string(e.what()), what);
  EXPECT_EQ(e.line(), 2u);
  EXPECT_EQ(e.column(), 13u);
  EXPECT_EQ(e.pointer(), "/schema");
  EXPECT_EQ(e.reason().rfind("syntax error while parsing value - unexpected ','", 0), 0u)
      << e.reason();
  const JsonInputError end = error_of("{\"a\": [1, 2");
  EXPECT_NE(end.reason().find("end of input"), std::string::npos) << end.reason();
  EXPECT_EQ(end.line(), 1u);
}

TEST(BoundedParse, DiscardedInsteadOfThrowing) {
  std::string error;
  EXPECT_TRUE(calbench::jsonio::parse_or_discarded(nested_arrays(100), &error).is_discarded());
  EXPECT_EQ(error, "1:65: nesting deeper than 64 levels");
  EXPECT_TRUE(calbench::jsonio::parse_or_discarded("[1e400]").is_discarded());
  EXPECT_EQ(calbench::jsonio::parse_or_discarded("[1]"), json::array({1}));
}

}  // namespace
