// The table of a DUT's history (daemon/tables/history_table.cpp) from the history the API
// answers (daemon/server/dut_history.cpp): the table of each kind of history byte for byte as
// kept in tests/daemon/data/history-tables.txt; the table calbenchd answers as text/plain
// (dut_history_table) the same text as the table of its JSON answer; any JSON document laid out
// without a fault.
//   CALBENCH_WRITE_HISTORY_TABLES=1 test_records_history   writes the kept tables anew
#include <gtest/gtest.h>

#include <cstdlib>
#include <fstream>
#include <nlohmann/json.hpp>
#include <optional>
#include <sstream>

#include <limits>

#include "calbench/store/record_store.hpp"
#include "dut_history.hpp"
#include "history_table.hpp"

namespace {

using nlohmann::json;
namespace store = calbench::store;

const std::string kept_tables =
    std::string(CALBENCH_SOURCE_DIR) + "/tests/daemon/data/history-tables.txt";

store::RunHeadlines completed(int number, const std::string& ended,
                              std::vector<store::CalibratedValue> values) {
  return {"bench-" + std::to_string(number % 3),
          "run-" + std::to_string(number),
          "completed",
          "quick-check",
          ended,
          ended,
          number % 5 == 0,
          std::move(values)};
}

// A tumble calibration of every axis whose values drift by `step` a calibration.
std::vector<store::CalibratedValue> every_axis(int number, double step) {
  std::vector<store::CalibratedValue> values;
  for (const char* axis : {"X", "Y", "Z"}) {
    values.push_back({"tumble", axis, "bias_v", 8.58 + step * number, 2.5e-4, 5.1e-4, 2.04});
    values.push_back(
        {"tumble", axis, "scale_factor_v_per_g", 1.58 - step * number, 1.5e-4, 3.2e-4, 2.1});
  }
  return values;
}

std::string day(int n) {
  char text[40];
  std::snprintf(text, sizeof text, "20%02d-%02d-%02dT10:00:00.000000Z", 20 + n / 300,
                1 + n / 28 % 12, 1 + n % 28);
  return text;
}

struct History {
  std::string name;
  store::Dut dut;
  std::vector<store::RunHeadlines> runs;
};

// Histories of each kind the table lays out differently.
std::vector<History> histories() {
  const store::Dut full{"SN-0042", "Acme", "ACC-3", "Lab A", "Customer B", "", ""};
  const store::Dut bare{"SN-ü-7", "", "", "", "", "", ""};
  std::vector<History> h;
  h.push_back({"none", bare, {}});
  h.push_back({"one", full, {completed(1, day(1), every_axis(1, 1e-5))}});
  h.push_back({"only a failed run",
               full,
               {{"bench-a", "run-9", "failed", "quick-check", day(2), day(3), false, {}}}});
  std::vector<store::RunHeadlines> many;
  for (int i = 0; i < 40; ++i) many.push_back(completed(i, day(3 * i), every_axis(i, 3e-5)));
  many.insert(many.begin() + 7,
              {"bench-b", "run-x", "aborted", "paper-3axis", day(20), day(21), false, {}});
  h.push_back({"many that agree and drift", full, many});
  std::vector<store::RunHeadlines> odd;
  // Without U (u only), without u or U, one axis missing, a value missing, values of 0 and
  // negative ones, the same time twice, a U that rounds up a digit.
  odd.push_back(completed(
      1, day(1),
      {{"tumble", "X", "bias_v", -0.0012345, 2.5e-4, std::nullopt, std::nullopt},
       {"tumble", "X", "scale_factor_v_per_g", 1.0, std::nullopt, std::nullopt, std::nullopt},
       {"tumble", "Y", "bias_v", 0.0, 1e-6, 0.0, 2.0}}));
  odd.push_back(
      completed(2, day(1),
                {{"tumble", "X", "bias_v", 12345.678, 0.000995, 0.00199, 2.0},
                 {"tumble", "Z", "scale_factor_v_per_g", -1.23456789e-7, 1e-9, 2.5e-9, 2.5}}));
  odd.push_back(completed(3, day(9),
                          {{"tumble", "X", "bias_v", 12345.6, 0.5, 1.0, 2.0},
                           {"tumble", "X", "scale_factor_v_per_g", 1.01, 0.001, 0.002, 1.96},
                           {"tumble", "Z", "scale_factor_v_per_g", 2.0, 0.1, 0.2, 2.0}}));
  h.push_back({"odd values", bare, odd});
  return h;
}

std::string tables_of_histories() {
  std::string out;
  for (const History& h : histories()) {
    out += "=== " + h.name + "\n";
    out += calbench::tables::history_table(calbench::daemon::dut_history_json(h.dut, h.runs));
  }
  return out;
}

TEST(HistoryTable, EachKindOfHistoryLaidOutAsKept) {
  const std::string tables = tables_of_histories();
  if (std::getenv("CALBENCH_WRITE_HISTORY_TABLES")) std::ofstream(kept_tables) << tables;
  std::ifstream in(kept_tables);
  ASSERT_TRUE(in) << kept_tables;
  std::stringstream kept;
  kept << in.rdbuf();
  EXPECT_EQ(tables, kept.str());
  std::string daemons_tables;
  for (const History& h : histories())
    daemons_tables += "=== " + h.name + "\n" + calbench::daemon::dut_history_table(h.dut, h.runs);
  EXPECT_EQ(daemons_tables, kept.str());
}

// What `calbench history` prints: calbenchd's table, and the table calbench made from the API's
// JSON before calbenchd laid it out (and still makes from a daemon that answers JSON).
TEST(HistoryTable, TheDaemonsTableIsTheTableOfItsJson) {
  std::vector<History> all = histories();
  // A DUT's 1,000 calibrations.
  std::vector<store::RunHeadlines> runs;
  for (int i = 0; i < 1000; ++i) runs.push_back(completed(i, day(i), every_axis(i, 1e-6)));
  all.push_back({"1,000", {"SN-1000", "Acme", "ACC-3", "", "", "", ""}, runs});
  // Numbers that are no finite double (the API's text writes them null).
  constexpr double nan = std::numeric_limits<double>::quiet_NaN();
  constexpr double inf = std::numeric_limits<double>::infinity();
  all.push_back({"not finite",
                 {"SN-NAN", "", "", "", "", "", ""},
                 {completed(1, day(1),
                            {{"tumble", "X", "bias_v", nan, 2.5e-4, 5e-4, 2.0},
                             {"tumble", "X", "scale_factor_v_per_g", 1.5, inf, 3e-4, 2.0},
                             {"tumble", "Y", "bias_v", 8.5, 2.5e-4, nan, 2.0},
                             {"tumble", "Y", "scale_factor_v_per_g", 1.5, 1e-4, 3e-4, -inf}}),
                  completed(2, day(5), every_axis(2, 1e-5))}});
  for (const History& h : all) {
    const std::string table = calbench::daemon::dut_history_table(h.dut, h.runs);
    const std::string text = calbench::daemon::dut_history_text(h.dut, h.runs);
    EXPECT_EQ(table, calbench::tables::history_table(json::parse(text))) << h.name;
    if (h.name == "1,000") {
      EXPECT_NE(table.find(": 1000 calibrations\n"), std::string::npos);
    }
  }
}

// Documents that are no history the server writes (from a daemon that answers JSON, which
// calbench lays out itself): members named twice, members of the wrong kind, other shapes
// altogether, each a table without a fault.
TEST(HistoryTable, AnyDocumentIsLaidOutWithoutAFault) {
  const std::string axes_and_quantities =
      R"("axes": ["X", "Y"], "quantities": [{"quantity": "bias_v", "label": "bias", "unit": "V"},
         {"quantity": "scale", "label": "scale", "unit": "1"}])";
  const std::vector<std::string> documents = {
      "{}",
      "[]",
      "[1, {\"calibrations\": []}]",
      "\"text\"",
      "null",
      R"({"dut": {"serial": "S"}, "calibrations": 3})",
      R"({"calibrations": {"a": 1}, "dut": 5})",
      R"({"calibrations": [1, [2], null, {"run": 7}], )" + axes_and_quantities + "}",
      R"({"calibrations": [{"run": "a", "ended": "2026-01-01T00:00:00Z", "bench": "b",
          "values": {"X": {"bias_v": {"value": 1, "u": 0.5, "U": 1, "k": 2}, "scale": 3},
                     "Y": {}}}], )" +
          axes_and_quantities + "}",
      R"({"calibrations": [{"run": "a", "run": 5, "bench": "b", "bench": "c",
          "values": {"X": {"bias_v": {"value": 1}}},
          "values": {"Y": {"bias_v": {"value": 2.5, "value": "no", "u": 0.1, "u": 0.2}},
                     "X": {"bias_v": {"value": 1}}, "X": 4, "Y": {"scale": {"value": -1e-9}}}}],
         "calibrations": [{"run": "last", "values": {"X": {"bias_v": {"value": true, "u": 1}}}}],
         )" +
          axes_and_quantities + "}",
      R"({"calibrations": [{"values": [1, 2]}, {"values": {"X": []}},
          {"values": {"X": {"bias_v": [1], "scale": {"value": 1e300, "U": 1e-300, "k": 18446744073709551615}}}}],
          "drift": {"X": {"bias_v": {"drift_per_year": 1, "u_per_year": 0.1}}},
          "agreement": {"latest": {"run": "a"}, "axes": {"X": {"bias_v": {"en": 0.5, "agrees": true}}}},
          "other_runs": [{"run": "r", "state": "failed"}], )" +
          axes_and_quantities + "}",
  };
  // Escapes and bytes beyond ASCII,
  // numbers beyond a 64-bit integer, white space of every kind.
  const std::vector<std::string> more = {
      R"({"dut": {"serial": "S\u00fc\ud83d\ude00 \"q\" \\ \/ \b\f\n\r\t"}, "calibrations": [
          {"run": "r\u0041", "bench": "Prüfstand", "values": {"X": {"bias_v": {"value": -0}}}}], )" +
          axes_and_quantities + "}",
      R"({"calibrations": [{"run": "big", "values": {"X": {"bias_v": {"value":
          18446744073709551616, "u": -9223372036854775809, "U": 1E+2, "k": -0.0e-0}}}}], )" +
          axes_and_quantities + "}",
      "\t\r\n {\"calibrations\" :\n[ {\"run\"\t: \"w\" , \"values\" : { \"Y\" : { \"scale\" : "
      "{ \"value\" : 5e-324 } } } } ] , " +
          axes_and_quantities + " }\r\n",
  };
  // A member named twice, each on its own.
  const std::vector<std::string> twice = {
      R"({"calibrations": [{"values": {"X": {"bias_v": {"value": 1}}},
          "values": {"Y": {"bias_v": {"value": 2}}}}], )",
      R"({"calibrations": [{"values": {"X": {"bias_v": {"value": 1}}, "X": 4}}], )",
      R"({"calibrations": [{"values": {"X": {"bias_v": {"value": 1}}, "X": {}}}], )",
      R"({"calibrations": [{"values": {"X": {"bias_v": {"value": 1}, "bias_v": 5}}}], )",
      R"({"calibrations": [{"values": {"X": {"bias_v": {"value": 1, "U": 2, "value": "s"}}}}], )",
      R"({"calibrations": [{"values": {"X": {"bias_v": {"value": 1, "U": 2, "U": null}}}}], )",
      R"({"calibrations": [{"run": "a", "ended": "2026-01-01", "run": 5, "ended": "2025-01-01",
          "bench": "b", "bench": {}, "values": {"X": {"scale": 1}}}], )",
      R"({"calibrations": [{"run": "first"}], "calibrations": 5, )",
      R"({"calibrations": 5, "calibrations": [{"run": "second", "values": {"X": {"a": 1}}}], )",
  };
  std::vector<std::string> named_twice_v;
  for (const std::string& d : twice) named_twice_v.push_back(d + axes_and_quantities + "}");
  const std::vector<std::string>& named_twice = named_twice_v;
  for (const std::vector<std::string>* set : {&documents, &more, &named_twice})
    for (const std::string& d : *set) {
      std::string table;
      EXPECT_NO_THROW(table = calbench::tables::history_table(json::parse(d))) << d;
      EXPECT_EQ(table.rfind("DUT ", 0), 0u) << d;
    }
}

}  // namespace
