// Every validation error path: the exact pointer, the reason, and all errors at once.
#include <gmock/gmock.h>
#include <gtest/gtest.h>

#include <fstream>

#include "test_support.hpp"

namespace calbench::sequences::test {
namespace {

using ::testing::HasSubstr;
using json = nlohmann::json;

// The one error of a document that should have exactly one.
ValidationError only_error(const json& doc, const instruments::BenchConfig& bench = sim_bench()) {
  const std::vector<ValidationError> errors = validate(doc, bench);
  EXPECT_EQ(errors.size(), 1u) << [&] {
    std::string all;
    for (const ValidationError& e : errors) all += e.to_string() + "\n";
    return all;
  }();
  return errors.empty() ? ValidationError{} : errors.front();
}

#define EXPECT_ONE_ERROR(doc, expected_pointer, reason_part)     \
  do {                                                           \
    const ValidationError e_ = only_error(doc);                  \
    EXPECT_EQ(e_.source, "t.json");                              \
    EXPECT_EQ(e_.pointer, expected_pointer);                     \
    EXPECT_THAT(e_.reason, HasSubstr(reason_part)) << e_.reason; \
  } while (0)

TEST(Validation, TheBaseSequenceIsValidOnBothBenches) {
  EXPECT_TRUE(validate(valid_sequence(), sim_bench()).empty());
  EXPECT_TRUE(validate(valid_sequence(), example_bench()).empty());
}

TEST(Validation, InvalidJsonIsOneErrorWithTheBytePosition) {
  const std::vector<ValidationError> errors =
      validate_sequence("{\n  \"schema\": ,\n}", "bad.json", sim_bench());
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].source, "bad.json");
  EXPECT_EQ(errors[0].pointer, "");
  // The ',' is the 15th byte.
  EXPECT_THAT(errors[0].reason, HasSubstr("not valid JSON at byte 15 (line 2, column 13)"));
  EXPECT_THAT(errors[0].reason, HasSubstr("unexpected ','"));
  EXPECT_EQ(errors[0].to_string().rfind("bad.json: /: not valid JSON", 0), 0u);
}

TEST(Validation, TruncatedJsonNamesTheEnd) {
  const std::string text = valid_sequence().dump();  // one line
  const std::vector<ValidationError> errors =
      validate_sequence(text.substr(0, text.size() - 1), "cut.json", sim_bench());
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_THAT(errors[0].reason, HasSubstr("at byte " + std::to_string(text.size())));
  EXPECT_THAT(errors[0].reason, HasSubstr("end of input"));
}

TEST(Validation, DocumentNotAnObject) {
  const std::vector<ValidationError> errors = validate_sequence("[1, 2]", "t.json", sim_bench());
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].pointer, "");
  EXPECT_THAT(errors[0].reason, HasSubstr("must be an object (got an array)"));
}

TEST(Validation, WrongSchemaString) {
  json d = valid_sequence();
  d["schema"] = "calbench.sequence/2";
  EXPECT_ONE_ERROR(d, "/schema", "must be \"calbench.sequence/1\" (got \"calbench.sequence/2\")");
}

TEST(Validation, UnknownStepType) {
  json d = valid_sequence();
  d["steps"][1] = {{"type", "jump"}, {"stage", "index"}};
  EXPECT_ONE_ERROR(d, "/steps/1/type",
                   "must be one of \"home\", \"move\", \"sweep\", \"dwell\", \"prompt\" or "
                   "\"park\" (got \"jump\")");
}

TEST(Validation, MissingStepType) {
  json d = valid_sequence();
  d["steps"][3].erase("type");
  EXPECT_ONE_ERROR(d, "/steps/3/type", "missing required field");
}

TEST(Validation, MissingRequiredField) {
  json d = valid_sequence();
  d["steps"][2].erase("count");
  EXPECT_ONE_ERROR(d, "/steps/2/count", "missing required field");
}

TEST(Validation, MissingTopLevelField) {
  json d = valid_sequence();
  d.erase("steps");
  EXPECT_ONE_ERROR(d, "/steps", "missing required field");
}

TEST(Validation, WrongType) {
  json d = valid_sequence();
  d["steps"][2]["count"] = "ten";
  EXPECT_ONE_ERROR(d, "/steps/2/count", "must be an integer (got \"ten\")");
  d = valid_sequence();
  d["steps"][1]["position_deg"] = true;
  EXPECT_ONE_ERROR(d, "/steps/1/position_deg", "must be a number (got true)");
  d = valid_sequence();
  d["steps"][2] = 5;
  EXPECT_ONE_ERROR(d, "/steps/2", "must be an object (got 5)");
}

TEST(Validation, NumberOrAutoSaysBoth) {
  json d = valid_sequence();
  d["meter"]["range_v"] = "big";
  EXPECT_ONE_ERROR(d, "/meter/range_v", "must be a number or \"auto\" (got \"big\")");
  d = valid_sequence();
  d["meter"]["trigger_delay_s"] = "later";
  EXPECT_ONE_ERROR(d, "/meter/trigger_delay_s",
                   "must be a number from 0 to 3600 or \"auto\" (got \"later\")");
}

TEST(Validation, UnknownTopLevelKeyTypo) {
  json d = valid_sequence();
  d["metter"] = {{"nplc", 1}};
  EXPECT_ONE_ERROR(d, "/metter", "unknown field (did you mean \"meter\"?)");
}

TEST(Validation, UnknownKeyInAStepListsTheFields) {
  json d = valid_sequence();
  d["steps"][4]["colour"] = "red";
  EXPECT_ONE_ERROR(d, "/steps/4/colour", "unknown field (expected \"message\" or \"type\")");
}

TEST(Validation, EveryUnknownKeyOfAnObjectIsReported) {
  json d = valid_sequence();
  d["meter"]["npcl"] = 1;
  d["meter"]["samples"] = 3;
  const std::vector<ValidationError> errors = validate(d);
  ASSERT_EQ(errors.size(), 2u);
  EXPECT_EQ(errors[0].pointer, "/meter/npcl");
  EXPECT_THAT(errors[0].reason, HasSubstr("did you mean \"nplc\"?"));
  EXPECT_EQ(errors[1].pointer, "/meter/samples");
}

TEST(Validation, UnknownStage) {
  json d = valid_sequence();
  d["steps"][1]["stage"] = "tilt";
  EXPECT_ONE_ERROR(d, "/steps/1/stage",
                   "no stage \"tilt\" on the bench \"simulated paper bench\" (it has \"sweep\", "
                   "\"index\")");
  d = valid_sequence();
  d["steps"][0]["stages"] = {"sweep", "tilt"};
  EXPECT_ONE_ERROR(d, "/steps/0/stages/1", "no stage \"tilt\"");
  d = valid_sequence();
  d["steps"][5]["positions_deg"] = {{"sweep", 0}, {"tilt", 0}};
  EXPECT_ONE_ERROR(d, "/steps/5/positions_deg/tilt", "no stage \"tilt\"");
}

TEST(Validation, StageListedTwice) {
  json d = valid_sequence();
  d["steps"][0]["stages"] = {"sweep", "sweep"};
  EXPECT_ONE_ERROR(d, "/steps/0/stages/1", "\"sweep\" is listed twice");
}

TEST(Validation, SweepOnAStageThatDoesNotTilt) {
  json d = valid_sequence();
  d["steps"][2]["stage"] = "index";
  EXPECT_ONE_ERROR(d, "/steps/2/stage", "is not the sweep stage");
}

TEST(Validation, UnknownChannelName) {
  json d = valid_sequence();
  d["steps"][3]["channels"] = {"u_z", "u_w"};
  EXPECT_ONE_ERROR(d, "/steps/3/channels/1",
                   "must be one of \"u_x\", \"u_y\" or \"u_z\" (got \"u_w\")");
}

TEST(Validation, ChannelWithoutAMeterOnTheBench) {
  // The simulated bench without its u_z meter.
  json bench_json = json::parse(std::ifstream(source_dir() / "config/sim-bench.json"));
  bench_json["meters"].erase(2);
  const instruments::BenchConfig two_meters =
      instruments::parse_bench_config(bench_json.dump(), "two-meters.json");
  json d = valid_sequence();
  d["steps"][3]["channels"] = {"u_x", "u_z"};
  const ValidationError e = only_error(d, two_meters);
  EXPECT_EQ(e.pointer, "/steps/3/channels/1");
  EXPECT_THAT(e.reason, HasSubstr("no meter reads channel \"u_z\""));
  // Omitted channels mean every channel the bench reads.
  const Sequence s = parse_sequence(valid_sequence().dump(), "t.json", two_meters);
  EXPECT_EQ(std::get<DwellStep>(s.steps[3]).channels,
            (std::vector<calibration::Axis>{calibration::Axis::x, calibration::Axis::y}));
  // A sweep of Z cannot be calibrated without u_z.
  d = valid_sequence();
  d["steps"][2]["axis"] = "Z";
  const ValidationError z = only_error(d, two_meters);
  EXPECT_EQ(z.pointer, "/steps/2/axis");
  EXPECT_THAT(z.reason, HasSubstr("no meter reads u_z, the output of the axis under test Z"));
}

TEST(Validation, SweepMustReadTheAxisUnderTest) {
  json d = valid_sequence();
  d["steps"][2]["channels"] = {"u_y", "u_z"};
  EXPECT_ONE_ERROR(d, "/steps/2/channels", "must include u_x, the output of the axis under test X");
}

TEST(Validation, ChannelListedTwice) {
  json d = valid_sequence();
  d["steps"][2]["channels"] = {"u_x", "u_x"};
  EXPECT_ONE_ERROR(d, "/steps/2/channels/1", "\"u_x\" is listed twice");
}

TEST(Validation, Nplc5) {
  json d = valid_sequence();
  d["meter"]["nplc"] = 5;
  EXPECT_ONE_ERROR(d, "/meter/nplc",
                   "5 is not an integration time of the 34401A (NPLC 0.02, 0.2, 1, 10 or 100)");
  for (const double ok : nplc_values) {
    d["meter"]["nplc"] = ok;
    EXPECT_TRUE(validate(d).empty()) << ok;
    EXPECT_EQ(parse_sequence(d.dump(), "t.json", sim_bench()).meter.nplc, ok);
  }
}

TEST(Validation, Samples513) {
  json d = valid_sequence();
  d["meter"]["samples_per_position"] = 513;
  EXPECT_ONE_ERROR(d, "/meter/samples_per_position", "513 is outside 1..512");
  d["meter"]["samples_per_position"] = 512;
  EXPECT_EQ(parse_sequence(d.dump(), "t.json", sim_bench()).meter.samples_per_position, 512);
  d["meter"]["samples_per_position"] = 0;
  EXPECT_ONE_ERROR(d, "/meter/samples_per_position", "0 is outside 1..512");
}

TEST(Validation, Dwell0) {
  json d = valid_sequence();
  d["steps"][3]["readings"] = 0;
  EXPECT_ONE_ERROR(d, "/steps/3/readings", "0 is outside 1..512");
  d["steps"][3]["readings"] = 513;
  EXPECT_ONE_ERROR(d, "/steps/3/readings", "513 is outside 1..512");
}

TEST(Validation, Count0) {
  json d = valid_sequence();
  d["steps"][2]["count"] = 0;
  const ValidationError e = only_error(d);
  EXPECT_EQ(e.pointer, "/steps/2/count");
  EXPECT_EQ(e.reason, "0 is outside 1..10000");
  EXPECT_EQ(e.to_string(), "t.json: /steps/2/count: 0 is outside 1..10000");
}

TEST(Validation, StepDeg0) {
  json d = valid_sequence();
  d["steps"][2]["step_deg"] = 0;
  EXPECT_ONE_ERROR(d, "/steps/2/step_deg", "must not be 0");
}

TEST(Validation, SweepWiderThanTheSoftLimits) {
  json d = valid_sequence();
  d["steps"][2]["step_deg"] = 10;
  d["steps"][2]["count"] = 75;  // 740 deg of span: exactly the sim bench's room
  EXPECT_TRUE(validate(d).empty());
  d["steps"][2]["count"] = 76;
  EXPECT_ONE_ERROR(d, "/steps/2/count",
                   "the sweep spans 750 deg, more than the 740 deg between the soft limits");
}

TEST(Validation, MoveOutsideSoftLimits) {
  json d = valid_sequence();
  d["steps"][1]["position_deg"] =
      200;  // inside the sim bench's index limits, outside the example's
  EXPECT_TRUE(validate(d, sim_bench()).empty());
  const ValidationError e = only_error(d, example_bench());
  EXPECT_EQ(e.pointer, "/steps/1/position_deg");
  EXPECT_THAT(e.reason,
              HasSubstr("200 deg is outside the soft limits [-185, 185] deg of stage \"index\""));
  d["steps"][1]["position_deg"] = -370.5;
  EXPECT_ONE_ERROR(d, "/steps/1/position_deg", "-370.5 deg is outside the soft limits");
}

TEST(Validation, ParkOutsideSoftLimits) {
  json d = valid_sequence();
  d["steps"][5]["positions_deg"] = {{"index", 380}};
  EXPECT_ONE_ERROR(d, "/steps/5/positions_deg/index", "380 deg is outside the soft limits");
}

TEST(Validation, BadRange) {
  json d = valid_sequence();
  d["meter"]["range_v"] = 5;
  EXPECT_ONE_ERROR(d, "/meter/range_v", "5 V is not a DC range of the 34401A");
  for (const double ok : dc_ranges_v) {
    d["meter"]["range_v"] = ok;
    EXPECT_TRUE(validate(d).empty()) << ok;
  }
  d["meter"]["range_v"] = "auto";
  EXPECT_FALSE(parse_sequence(d.dump(), "t.json", sim_bench()).meter.range_v.has_value());
}

TEST(Validation, ResolutionWithoutRange) {
  json d = valid_sequence();
  d["meter"]["range_v"] = "auto";
  d["meter"]["resolution_v"] = 1e-5;
  EXPECT_ONE_ERROR(d, "/meter/resolution_v", "needs a numeric range_v");
  d["meter"].erase("range_v");  // omitted: auto
  EXPECT_ONE_ERROR(d, "/meter/resolution_v", "needs a numeric range_v");
  d["meter"]["range_v"] = 10;
  const Sequence s = parse_sequence(d.dump(), "t.json", sim_bench());
  ASSERT_TRUE(s.meter.resolution_v.has_value());
  EXPECT_EQ(*s.meter.resolution_v, 1e-5);
}

TEST(Validation, ResolutionCheckIsSkippedWhenTheRangeIsWrong) {
  json d = valid_sequence();
  d["meter"]["range_v"] = "big";
  d["meter"]["resolution_v"] = 1e-5;
  EXPECT_ONE_ERROR(d, "/meter/range_v", "must be a number or \"auto\"");
}

TEST(Validation, TriggerDelayAndMotion) {
  json d = valid_sequence();
  d["meter"]["trigger_delay_s"] = -1;
  EXPECT_ONE_ERROR(d, "/meter/trigger_delay_s",
                   "must be a number from 0 to 3600 or \"auto\" (got -1)");
  d = valid_sequence();
  d["motion"] = {{"speed_deg_per_s", 0}};
  EXPECT_ONE_ERROR(d, "/motion/speed_deg_per_s", "must be > 0");
  d["motion"] = {{"settle_s", -0.1}};
  EXPECT_ONE_ERROR(d, "/motion/settle_s", "-0.1 is outside 0..3600");
}

TEST(Validation, EmptyThings) {
  json d = valid_sequence();
  d["steps"] = json::array();
  EXPECT_ONE_ERROR(d, "/steps", "must hold at least 1 item");
  d = valid_sequence();
  d["steps"][4]["message"] = "";
  EXPECT_ONE_ERROR(d, "/steps/4/message", "must not be empty");
  d = valid_sequence();
  d["name"] = "";
  EXPECT_ONE_ERROR(d, "/name", "must not be empty");
}

TEST(Validation, ThreeIndependentErrorsAtOnce) {
  json d = valid_sequence();
  d["meter"]["nplc"] = 5;                 // semantic
  d["steps"][1]["stage"] = "tilt";        // semantic, needs the bench
  d["steps"][2]["count"] = "thirty-six";  // schema
  const std::vector<ValidationError> errors = validate(d);
  ASSERT_EQ(errors.size(), 3u);
  // In document order.
  EXPECT_EQ(errors[0].pointer, "/meter/nplc");
  EXPECT_EQ(errors[1].pointer, "/steps/1/stage");
  EXPECT_EQ(errors[2].pointer, "/steps/2/count");
  EXPECT_THAT(errors[2].reason, HasSubstr("must be an integer"));

  try {
    (void)parse_sequence(d.dump(), "t.json", sim_bench());
    FAIL() << "no SequenceError";
  } catch (const SequenceError& e) {
    EXPECT_EQ(e.errors(), errors);
    EXPECT_THAT(e.what(), HasSubstr("t.json: /meter/nplc: 5 is not"));
    EXPECT_THAT(e.what(), HasSubstr("\nt.json: /steps/1/stage: no stage"));
    EXPECT_THAT(e.what(), HasSubstr("\nt.json: /steps/2/count: must be an integer"));
  }
}

TEST(Validation, ErrorsAreInDocumentOrderWithNumericIndices) {
  json d = valid_sequence();
  for (int i = 0; i < 11; ++i) d["steps"].push_back({{"type", "dwell"}, {"readings", 10}});
  d["steps"][10]["readings"] = 0;
  d["steps"][2]["count"] = 0;
  const std::vector<ValidationError> errors = validate(d);
  ASSERT_EQ(errors.size(), 2u);
  EXPECT_EQ(errors[0].pointer, "/steps/2/count");
  EXPECT_EQ(errors[1].pointer, "/steps/10/readings");
}

TEST(Validation, PointersEscapeSlashAndTilde) {
  json d = valid_sequence();
  d["steps"][5]["positions_deg"] = {{"a/b~c", 0}};
  EXPECT_ONE_ERROR(d, "/steps/5/positions_deg/a~1b~0c", "no stage \"a/b~c\"");
}

TEST(Validation, LoadSequenceOfAMissingFile) {
  try {
    (void)load_sequence("/nonexistent/seq.json", sim_bench());
    FAIL() << "no SequenceError";
  } catch (const SequenceError& e) {
    ASSERT_EQ(e.errors().size(), 1u);
    EXPECT_EQ(e.errors()[0].source, "/nonexistent/seq.json");
    EXPECT_EQ(e.errors()[0].pointer, "");
    EXPECT_THAT(e.errors()[0].reason, HasSubstr("cannot open"));
  }
}

TEST(Validation, ErrorAsJson) {
  const ValidationError e{"t.json", "/steps/2/count", "must be >= 1"};
  EXPECT_EQ(
      e.to_json(),
      json({{"source", "t.json"}, {"pointer", "/steps/2/count"}, {"reason", "must be >= 1"}}));
}

}  // namespace
}  // namespace calbench::sequences::test

namespace calbench::sequences::test {
namespace {

// A hostile body (the HTTP API passes bodies through here) gets errors, not a crash.
TEST(Validation, DeeplyNestedValuesAreRejectedWithoutRecursingIntoThem) {
  const std::string deep = std::string(20000, '[') + std::string(20000, ']');
  const std::string text =
      R"({"schema": "calbench.sequence/1", "name": "t", "metadata": {"notes": )" + deep +
      R"(}, "steps": [)" + deep + "]}";
  const std::vector<ValidationError> errors = validate_sequence(text, "deep.json", sim_bench());
  // Refused while parsing, at the first value nested too deep: nothing recursive ever sees it.
  ASSERT_EQ(errors.size(), 1u);
  EXPECT_EQ(errors[0].pointer.rfind("/metadata/notes/0/0/", 0), 0u) << errors[0].pointer;
  EXPECT_THAT(errors[0].reason, ::testing::HasSubstr("nesting deeper than 64 levels"));
}

TEST(Validation, NonAsciiAndOddKeysDoNotConfuseThePointers) {
  nlohmann::json d = valid_sequence();
  d["steps"][1]["stage"] = "\xc3\xa9tage";  // "étage"
  d["[x]"] = 1;
  const std::vector<ValidationError> errors = validate(d);
  ASSERT_EQ(errors.size(), 2u);
  EXPECT_EQ(errors[0].pointer, "/[x]");
  EXPECT_THAT(errors[0].reason, ::testing::HasSubstr("unknown field"));
  EXPECT_EQ(errors[1].pointer, "/steps/1/stage");
  EXPECT_THAT(errors[1].reason, ::testing::HasSubstr("no stage \"\xc3\xa9tage\""));
}

}  // namespace
}  // namespace calbench::sequences::test
