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
  Replay(const std::filesystem::path& run, double tolerance_deg);

  std::optional<SampleBatch> samples(const std::string& meter, std::size_t count, double sweep_deg,
                                     double index_deg);

  std::size_t positions(const std::string& meter) const;

 private:
  struct Entry {
    long step = 0;
    long position = 0;
    double sweep_deg = 0;
    double index_deg = 0;
    std::vector<double> samples_v;
    std::vector<std::string> faults;  // errors of the failed attempts, in order
    std::size_t used = 0;             // samples already served
    std::size_t faults_replayed = 0;
    bool done() const { return faults_replayed >= faults.size() && used >= samples_v.size(); }
  };
  struct MeterLog {
    std::vector<Entry> entries;
    std::size_t cursor = 0;
  };

  double tolerance_deg_;
  std::map<std::string, MeterLog> meters_;
};

}  // namespace calbench::simulator
