// A BenchIo without instruments for the Manager's tests: it answers like a noise-free sensor
// on the configured bench, counts its calls, and can hold a probe, a move or a measurement
// until the test lets it go, so that a test can look at the daemon in the middle of one.
#pragma once

#include <condition_variable>
#include <map>
#include <mutex>
#include <string>
#include <vector>

#include "calbench/instruments/bench_config.hpp"
#include "engine/bench_io.hpp"
#include "test_time.hpp"

namespace calbench::test {

// A point where a call can be held: hold(), then calls block in pass() until release(), or
// until allow(n) lets n of them through one by one.
class Gate {
 public:
  void hold() {
    std::lock_guard lock(mutex_);
    held_ = true;
  }
  void release() {
    std::lock_guard lock(mutex_);
    held_ = false;
    changed_.notify_all();
  }
  void allow(int n) {
    std::lock_guard lock(mutex_);
    permits_ += n;
    changed_.notify_all();
  }
  void pass() {
    std::unique_lock lock(mutex_);
    ++arrived_;
    changed_.notify_all();
    changed_.wait(lock, [&] { return !held_ || permits_ > 0; });
    if (held_) --permits_;
  }
  // Until `n` calls in all have reached the gate; false after the timeout.
  bool wait_arrived(int n, std::chrono::seconds timeout = std::chrono::seconds(20)) {
    std::unique_lock lock(mutex_);
    return changed_.wait_for(lock, test_support::within(timeout), [&] { return arrived_ >= n; });
  }
  int arrived() const {
    std::lock_guard lock(mutex_);
    return arrived_;
  }

 private:
  mutable std::mutex mutex_;
  std::condition_variable changed_;
  bool held_ = false;
  int permits_ = 0;
  int arrived_ = 0;
};

class FakeBenchIo : public daemon::BenchIo {
 public:
  explicit FakeBenchIo(instruments::BenchConfig bench) : bench_(std::move(bench)) {
    for (const auto& s : bench_.stages) position_deg_[s.name] = 0.0;
  }

  Gate probe_gate, move_gate, measure_gate;

  // Calls counted by name ("open", "probe", "move", "measure", "home", ...).
  int calls(const std::string& name) const {
    std::lock_guard lock(mutex_);
    const auto it = calls_.find(name);
    return it == calls_.end() ? 0 : it->second;
  }
  // While set, measure() throws a BenchFault that is not retryable (a persistent fault).
  void fail_measurements(bool on) {
    std::lock_guard lock(mutex_);
    fail_measure_ = on;
  }
  // probe() calls made while a campaign had the bench open (between open() and close()).
  int probes_during_campaign() const {
    std::lock_guard lock(mutex_);
    return probes_during_campaign_;
  }

  // No `override` on purpose: the interface grows (set_motion, homed, probe) while helpers
  // work in parallel, and these definitions then override without a change here.
  void open() {
    count("open");
    std::lock_guard lock(mutex_);
    open_ = true;
  }
  std::vector<std::pair<std::string, std::string>> identities() const {
    std::vector<std::pair<std::string, std::string>> ids;
    for (const auto& m : bench_.meters) ids.emplace_back(m.name, "HEWLETT-PACKARD,34401A,0,fake");
    return ids;
  }
  void configure_meters(const sequences::MeterSettings&, int samples) {
    count("configure");
    std::lock_guard lock(mutex_);
    samples_ = samples;
  }
  void set_motion(const std::string&, std::optional<double>, std::optional<double>) {
    count("set_motion");
  }
  void home(const std::string& stage) {
    count("home");
    std::lock_guard lock(mutex_);
    position_deg_[stage] = 0.0;
  }
  bool homed(const std::string&) { return true; }
  std::optional<std::string> reset_alarm(const std::string&) {
    count("reset_alarm");
    return std::nullopt;
  }
  double move(const std::string& stage, double target_deg) {
    count("move");
    move_gate.pass();
    std::lock_guard lock(mutex_);
    if (abort_) throw daemon::BenchAborted("aborted");
    position_deg_[stage] = target_deg;
    return target_deg;
  }
  std::vector<daemon::ChannelReading> measure(const std::vector<calibration::Axis>& channels) {
    count("measure");
    measure_gate.pass();
    std::lock_guard lock(mutex_);
    if (fail_measure_)
      throw daemon::BenchFault("dmm-x: overload on every reading", "dmm-x", "READ?", false);
    const double sweep = position_deg_[bench_.sweep_stage().name];
    const auto* index = bench_.index_stage();
    const calibration::Vector3 f =
        bench_.specific_force_g(sweep, index ? position_deg_[index->name] : 0.0);
    std::vector<daemon::ChannelReading> out;
    for (const calibration::Axis c : channels) {
      const int axis = static_cast<int>(c);
      daemon::ChannelReading r;
      r.channel = c;
      r.meter = bench_.meter_for(c) ? bench_.meter_for(c)->name : "dmm";
      // 2.5 V + 1 V/g, and a tiny ramp so that no two measurements are bit-identical.
      for (int k = 0; k < samples_; ++k)
        r.samples_v.push_back(2.5 + 1.0 * f[axis] + 1e-7 * double(++sample_counter_));
      out.push_back(std::move(r));
    }
    return out;
  }
  void recover(const std::string&) { count("recover"); }
  void stop_all() noexcept {}
  void request_abort() {
    std::lock_guard lock(mutex_);
    abort_ = true;
  }
  void clear_abort() {
    std::lock_guard lock(mutex_);
    abort_ = false;
  }
  std::vector<daemon::InstrumentStatus> status() const {
    std::lock_guard lock(mutex_);
    std::vector<daemon::InstrumentStatus> out;
    for (const auto& s : bench_.stages) {
      daemon::InstrumentStatus st;
      st.name = s.name;
      st.kind = "stage";
      st.connected = probed_ || open_;
      if (st.connected) st.position_deg = position_deg_.at(s.name);
      out.push_back(st);
    }
    for (const auto& m : bench_.meters) {
      daemon::InstrumentStatus st;
      st.name = m.name;
      st.kind = "meter";
      st.connected = probed_ || open_;
      if (st.connected) st.identity = "HEWLETT-PACKARD,34401A,0,fake";
      out.push_back(st);
    }
    return out;
  }
  void probe() {
    {
      std::lock_guard lock(mutex_);
      ++calls_["probe"];
      if (open_) ++probes_during_campaign_;
    }
    probe_gate.pass();
    std::lock_guard lock(mutex_);
    probed_ = true;
  }
  void close() noexcept {
    count("close");
    std::lock_guard lock(mutex_);
    open_ = false;
  }

 private:
  void count(const std::string& name) {
    std::lock_guard lock(mutex_);
    ++calls_[name];
  }

  const instruments::BenchConfig bench_;
  mutable std::mutex mutex_;
  std::map<std::string, int> calls_;
  std::map<std::string, double> position_deg_;
  int samples_ = 1;
  long sample_counter_ = 0;
  bool open_ = false;
  bool probed_ = false;
  bool abort_ = false;
  bool fail_measure_ = false;
  int probes_during_campaign_ = 0;
};

}  // namespace calbench::test
