// JSON the daemon cannot hold (a number beyond a double, nesting beyond 64 levels) is a
// validation error with a pointer, like any other bad value: 400 at the API, never a 500.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include "test_support.hpp"

namespace calbench::sequences::test {
namespace {

using ::testing::HasSubstr;

TEST(BoundedInput, NumberOverflowIsAnErrorAtItsPointer) {
  const std::vector<ValidationError> errors =
      validate_sequence("{\"schema\": 1e400}", "body", sim_bench());
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].source, "body");
  EXPECT_EQ(errors[0].pointer, "/schema");
  EXPECT_THAT(errors[0].reason, HasSubstr("number overflow parsing '1e400' (line 1, column 12)"));
  try {
    (void)parse_sequence("{\"schema\": 1e400}", "body", sim_bench());
    ADD_FAILURE() << "parsed";
  } catch (const SequenceError& e) {
    EXPECT_EQ(e.errors(), errors);
  }
  nlohmann::json d = valid_sequence();
  const std::string text = d.dump();
  const std::string deep =
      text.substr(0, text.size() - 1) + ", \"motion\": {\"settle_s\": -1e999}}";
  const std::vector<ValidationError> e2 = validate_sequence(deep, "t.json", sim_bench());
  ASSERT_EQ(e2.size(), 1u);
  EXPECT_EQ(e2[0].pointer, "/motion/settle_s");
}

TEST(BoundedInput, DeepNestingIsRefusedAtItsPointer) {
  const std::string text = "{\"schema\": \"calbench.sequence/1\", \"metadata\": {\"notes\": " +
                           std::string(100000, '[') + std::string(100000, ']') + "}}";
  const std::vector<ValidationError> errors = validate_sequence(text, "t.json", sim_bench());
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_THAT(errors[0].reason, HasSubstr("nesting deeper than 64 levels (line 1, column 119)"));
  EXPECT_EQ(errors[0].pointer.rfind("/metadata/notes/0/0", 0), 0u) << errors[0].pointer;
}

TEST(BoundedInput, SyntaxErrorsStillNameTheByte) {
  const std::vector<ValidationError> errors =
      validate_sequence("{\"a\": 1,}", "t.json", sim_bench());
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].pointer, "");
  EXPECT_THAT(errors[0].reason, HasSubstr("not valid JSON at byte 9 (line 1, column 9)"));
}

}  // namespace
}  // namespace calbench::sequences::test
