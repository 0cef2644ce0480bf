// Every simulator fault kind against the real calbench-sim and calbenchd, at open,
// configuration, measurement and motion: once (the run completes, the fault journaled) and
// persistently (the run fails naming the instrument and the command, then resumes to
// completion once the fault is cleared through the simulator's control endpoint).
#include "fault_bench.hpp"

namespace calbench::testing {
namespace {

struct MatrixCase {
  std::string name;
  std::string target;  // instrument
  std::string kind;
  std::string phase;  // open, configure, measure, motion
  bool persistent = false;
  json extra = json::object();  // delay_s, code
  int count = -1;               // requests affected; default: 1 once, 0 (every one) persistent
};

std::ostream& operator<<(std::ostream& out, const MatrixCase& c) { return out << c.name; }

class FaultMatrix : public ::testing::TestWithParam<MatrixCase> {};

TEST_P(FaultMatrix, RunEndsAsTheRetryPolicySays) {
  const MatrixCase& c = GetParam();
  const json config = fast_fault_bench();
  const std::vector<double> sweep = sweep_targets(config);
  BenchProcesses bench("matrix-" + c.name, 0.0, config);
  wait_for_probe(bench);

  // Where the fault strikes: the sweep stage's angle tells the phases apart (45 deg before
  // homing: open; the first position's angle: the meters' configuration; the third's: a
  // measurement, or for a stage its motion).
  const double at = c.phase == "open" ? 45.0 : c.phase == "configure" ? sweep[0] : sweep[2];
  json fault{{"target", c.target},
             {"kind", c.kind},
             {"count", c.count >= 0   ? c.count
                       : c.persistent ? 0
                                      : 1},
             {"when", {{"stage", "sweep"}, {"at_deg", at}, {"tolerance_deg", 0.01}}}};
  for (const auto& [k, v] : c.extra.items()) fault[k] = v;
  const json added = bench.control({{"op", "add_fault"}, {"fault", fault}});
  ASSERT_TRUE(added.value("ok", false)) << added.dump();

  const std::string id = bench.submit(quick_check);
  const json status = wait_for_run_end(bench, id);
  const json listed = bench.control({{"op", "list_faults"}});
  ASSERT_EQ(listed.value("faults", json::array()).size(), 1u) << listed.dump();
  EXPECT_GE(listed["faults"][0].value("fired", 0), 1) << "the fault struck: " << listed.dump();
  const auto records = journal_of(bench, id);
  std::vector<json> faults;
  for (const json& r : records)
    if (r["type"] == "fault" || r["type"] == "stage_fault") faults.push_back(r);
  // The Modbus link resends and reconnects once by itself: a one-off transport fault of a
  // stage may never reach the engine (the wire log has it). Every other fault is journaled.
  const bool absorbed_by_link = !c.persistent && c.target == "sweep" && c.kind != "exception";
  if (!absorbed_by_link) {
    ASSERT_FALSE(faults.empty()) << "the fault is journaled; " << status.dump();
    EXPECT_EQ(faults[0]["instrument"], c.target) << faults[0].dump();
    EXPECT_FALSE(faults[0].value("command", "").empty()) << faults[0].dump();
  }
  for (const json& f : faults) EXPECT_GE(f.value("attempt", 0), 1) << f.dump();

  if (!c.persistent) {
    ASSERT_EQ(status["state"], "completed") << status.dump() << "\n" << faults[0].dump();
  } else {
    ASSERT_EQ(status["state"], "failed") << status.dump();
    const std::string error = status.value("last_error", "");
    EXPECT_NE(error.find(c.target + " ("), std::string::npos) << error;
    EXPECT_NE(error.find("(" + faults[0]["command"].get<std::string>() + ")"), std::string::npos)
        << error << "\nfirst fault: " << faults[0].dump();
    const json cleared = bench.control({{"op", "clear_faults"}});
    ASSERT_TRUE(cleared.value("ok", false)) << cleared.dump();
    const auto resumed = bench.api().post("/api/v1/runs/" + id + "/resume", "");
    ASSERT_EQ(resumed.status, 202) << resumed.body;
    const json again = wait_for_run_end(bench, id);
    ASSERT_EQ(again["state"], "completed") << again.dump();
    if (c.kind == "alarm") {  // the latched alarm was reset on resume, journaled
      int resets = 0;
      for (const json& r : journal_of(bench, id))
        if (r["type"] == "alarm_reset" && r["stage"] == c.target) ++resets;
      EXPECT_EQ(resets, 1);
    }
  }
  const auto times = times_measured(journal_of(bench, id));
  ASSERT_EQ(times.size(), 18u);
  for (const auto& [position, n] : times) EXPECT_EQ(n, 1) << "position " << position;
}

std::vector<MatrixCase> matrix(bool persistent) {
  std::vector<MatrixCase> cases;
  const json meter_delay{{"delay_s", 3.0}};  // > any of the meters' reply timeouts
  const json stage_delay{{"delay_s", 0.5}};  // > Modbus's 0.2 s
  // Transient kinds: once at each phase of a meter, once in motion and at open for a stage.
  for (const std::string kind : {"drop", "delay", "garbage", "truncate", "silence"}) {
    // At configuration the first request is CONF, which has no reply to spoil: two requests
    // are struck there (CONF and the SYST:ERR? after it).
    for (const std::string phase : {"open", "configure", "measure"})
      cases.push_back({kind + "_once_at_" + phase, phase == "measure" ? "dmm-y" : "dmm-x", kind,
                       phase, false, kind == "delay" ? meter_delay : json::object(),
                       phase == "configure" ? 2 : -1});
    for (const std::string phase : {"open", "motion"})
      cases.push_back({"stage_" + kind + "_once_at_" + phase, "sweep", kind, phase, false,
                       kind == "delay" ? stage_delay : json::object()});
  }
  cases.push_back({"overload_once_at_measure", "dmm-z", "overload", "measure", false});
  cases.push_back(
      {"exception6_once_at_motion", "sweep", "exception", "motion", false, {{"code", 6}}});
  cases.push_back({"exception5_once_at_open", "sweep", "exception", "open", false, {{"code", 5}}});
  // Persistent (or physical: an alarm, a stall, exception 4 are not retried).
  for (const std::string kind : {"drop", "garbage", "truncate", "silence", "overload"})
    cases.push_back({kind + "_persistent_at_measure", "dmm-y", kind, "measure", true});
  cases.push_back({"silence_persistent_at_open", "dmm-x", "silence", "open", true});
  cases.push_back({"garbage_persistent_at_configure", "dmm-z", "garbage", "configure", true});
  for (const std::string kind : {"drop", "silence"})
    cases.push_back({"stage_" + kind + "_persistent_at_motion", "sweep", kind, "motion", true});
  cases.push_back(
      {"exception6_persistent_at_motion", "sweep", "exception", "motion", true, {{"code", 6}}});
  cases.push_back({"exception4_at_motion", "sweep", "exception", "motion", true, {{"code", 4}}, 1});
  // Physical faults of the drive: the run fails; once the cause is gone, the operator's resume
  // resets the latched alarm and re-homes before the next move.
  for (const std::string kind : {"alarm", "stall"})
    cases.push_back({"stage_" + kind + "_at_motion", "sweep", kind, "motion", true, {}, 1});
  std::erase_if(cases, [&](const MatrixCase& c) { return c.persistent != persistent; });
  return cases;
}

const auto case_name = [](const ::testing::TestParamInfo<MatrixCase>& info) {
  return info.param.name;
};
INSTANTIATE_TEST_SUITE_P(Once, FaultMatrix, ::testing::ValuesIn(matrix(false)), case_name);
INSTANTIATE_TEST_SUITE_P(Persistent, FaultMatrix, ::testing::ValuesIn(matrix(true)), case_name);

}  // namespace
}  // namespace calbench::testing
