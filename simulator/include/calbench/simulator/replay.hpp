// Replay of a run recorded by calbenchd: its journal (RUN_DIR/journal.jsonl) gives, per
// position, each meter's samples and the faults that happened there. At each position (matched
// by the stage angles the simulator holds) the meters answer with the recorded samples in
// order; recorded meter faults happen again, attempt by attempt, as no reply (a timeout). A
// position never recorded is an error in the log and no reply, never invented data.
// The format consumed is in simulator/README.md.
#pragma once

#include <filesystem>
#include <map>
#include <optional>
#include <string>
#include <vector>

#include "calbench/simulator/meter_34401a.hpp"

namespace calbench::simulator {

class Replay {
 public:
  // `run` is the run directory (holding journal.jsonl) or the journal file itself.
  // Throws std::runtime_error naming the file and line for a record it cannot read.
  // `meters`: the bench's meter names (faults of other instruments are not meter attempts).
  Replay(const std::filesystem::path& run, double tolerance_deg,
         const std::vector<std::string>& meters);

  std::optional<SampleBatch> samples(const std::string& meter, std::size_t count, double sweep_deg,
                                     double index_deg);

  std::size_t positions(const std::string& meter) const;

 private:
  // One meter at one recorded position. The daemon measures a position in attempts (all
  // meters each time) until one succeeds; every failed attempt left one fault record. So each
  // meter is served attempts_total times: a recorded fault of its own as no reply, else the
  // recorded samples (the same for every attempt: only the last one's were journaled).
  struct Entry {
    long step = 0;
    long position = 0;
    double sweep_deg = 0;
    double index_deg = 0;
    std::vector<double> samples_v;  // with the recorded overloads appended as 9.9E37
    std::vector<std::pair<int, std::string>> faults;  // (attempt, error) of this meter
    int attempts_total = 1;
    int attempt = 1;       // the attempt being served, 1-based
    std::size_t used = 0;  // samples of this attempt already served
    bool done() const { return attempt > attempts_total; }
  };
  struct MeterLog {
    std::vector<Entry> entries;
    std::size_t cursor = 0;
  };

  double tolerance_deg_;
  std::map<std::string, MeterLog> meters_;
};

}  // namespace calbench::simulator
