// What a run's end costs after its last sweep is journaled: the run's files as the recorder's
// sinks write them (daemon/run/file_sinks.cpp), on a copy of a kept run directory (its journal,
// run.json), each part timed on its own and the whole of each file with its fdatasync. Printed:
// the median and the minimum over the repeats of each part, the machine's load average.
//   bench_run_end RUN_DIR [--repeat N] [--page FILE]
// (default 20 repeats; RUN_DIR is copied, never written; --page: the report.html of the run.json
// as kept, for comparing two builds' pages)
// A kept run: CALBENCH_BENCH_KEEP=DIR bench_campaign 0.1 (DIR/campaign), or bench_engine.
#include <unistd.h>
#include <algorithm>
#include <chrono>
#include <cstdio>
#include <cstdlib>
#include <fstream>
#include <functional>
#include <map>
#include <optional>
#include <ostream>
#include <streambuf>
#include <string>
#include <vector>

#include "calbench/base/files.hpp"
#include "calbench/calibration/result_json.hpp"
#include "calbench/records/journal.hpp"
#include "engine/run_files.hpp"
#include "run/file_sinks.hpp"

namespace {

namespace fs = std::filesystem;
using namespace calbench;
using namespace calbench::daemon;

// Counts what is written, keeps nothing: the page's making without its file.
class CountingBuffer : public std::streambuf {
 public:
  std::size_t count() const { return count_; }

 protected:
  std::streamsize xsputn(const char*, std::streamsize n) override {
    count_ += std::size_t(n);
    return n;
  }
  int_type overflow(int_type c) override {
    if (!traits_type::eq_int_type(c, traits_type::eof())) ++count_;
    return traits_type::not_eof(c);
  }

 private:
  std::size_t count_ = 0;
};

// The last sweep's calibration as the recorder hands it to the sinks: its compact text (as a
// resumed run's is made from its journal).
std::string last_calibration_text(const fs::path& journal) {
  records::JournalReader reader(journal);
  std::string text;
  while (auto record = reader.next())
    if (const auto* sweep = record->get<records::SweepComplete>();
        sweep && !sweep->calibration.is_null())
      text = sweep->calibration.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
  return text;
}

struct Timings {
  std::map<std::string, std::vector<double>> ms;  // by part, in the order first timed
  std::vector<std::string> order;
  void time(const std::string& part, const std::function<void()>& work) {
    const auto t0 = std::chrono::steady_clock::now();
    work();
    const double elapsed =
        std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
    if (!ms.contains(part)) order.push_back(part);
    ms[part].push_back(elapsed);
  }
  void print() const {
    for (const std::string& part : order) {
      std::vector<double> v = ms.at(part);
      std::sort(v.begin(), v.end());
      std::printf("  %-58s median %7.2f ms  min %7.2f ms\n", part.c_str(), v[v.size() / 2],
                  v.front());
    }
  }
};

}  // namespace

int main(int argc, char** argv) {
  if (argc < 2) {
    // `make bench` runs every benchmark without arguments: this one needs a kept run.
    std::printf(
        "bench_run_end RUN_DIR [--repeat N]: a run directory kept by CALBENCH_BENCH_KEEP=DIR "
        "bench_campaign 0.1 (DIR/campaign) or bench_engine; none given, nothing measured\n");
    return 0;
  }
  const fs::path kept = argv[1];
  int repeat = 20;
  std::optional<fs::path> page_copy;
  for (int i = 2; i + 1 < argc; ++i) {
    if (std::string(argv[i]) == "--repeat") repeat = std::max(1, std::atoi(argv[i + 1]));
    if (std::string(argv[i]) == "--page") page_copy = argv[i + 1];
  }
  char scratch_template[] = "/tmp/bench_run_end.XXXXXX";
  const char* scratch_dir = ::mkdtemp(scratch_template);
  if (!scratch_dir) {
    std::perror("mkdtemp");
    return 1;
  }
  const fs::path dir = scratch_dir;
  for (const char* name : {"journal.jsonl", "run.json"}) fs::copy_file(kept / name, dir / name);
  const fs::path journal = dir / "journal.jsonl";
  const std::string text = last_calibration_text(journal);
  if (text.empty()) {
    std::fprintf(stderr, "%s: no sweep with a calibration in the journal\n", journal.c_str());
    return 1;
  }
  std::size_t page_bytes = 0;
  Timings t;
  for (int r = 0; r < repeat; ++r) {
    // The parts of ReportFile::end, each on its own.
    JournalDerived derived;
    t.time("report: derive_from_journal (first pass)", [&] {
      derived = derive_from_journal(
          journal,
          DeriveOptions{.readings_csv = false, .calibration_rows = false, .calibration = false});
    });
    const TextSource csv = readings_csv_source(journal, derived);
    t.time("report: readings_csv_source (second pass), counted", [&] {
      std::size_t n = 0;
      csv([&](std::string_view piece) { n += piece.size(); });
    });
    const ReportData data = report_data(std::move(derived));
    nlohmann::json run;
    t.time("report: read_run_info", [&] { run = read_run_info(dir / "run.json"); });
    calibration::CalibrationResult typed;
    t.time("report: calibration_from_json_text",
           [&] { typed = calibration::calibration_from_json_text(text); });
    t.time("report: to_json of the typed calibration", [&] {
      const nlohmann::json tree = calibration::to_json(typed);
      (void)tree;
    });
    t.time("report: write_report_html (typed) to a counter", [&] {
      CountingBuffer counter;
      std::ostream out(&counter);
      write_report_html(out, run, csv, &typed, data);
      page_bytes = counter.count();
    });
    // The sinks whole, with their files and fdatasyncs, in the recorder's order.
    t.time("sink: CalibrationJsonFile (write_calibration_json)",
           [&] { write_calibration_json(dir / "calibration.json", text); });
    RunEnding ending;
    ending.calibration.text = std::make_shared<const std::string>(text);
    RunInfoFile run_info(dir / "run.json");
    t.time("sink: RunInfoFile::end (run.json)", [&] { run_info.end(ending); });
    ReportFile report(dir);
    t.time("sink: ReportFile::end (report.html), the text handed over",
           [&] { report.end(ending); });
    // As the recorder hands the last sweep over: its typed value with the text.
    ending.calibration.result = std::make_shared<const calibration::CalibrationResult>(typed);
    ReportFile report_of_typed(dir);
    t.time("sink: ReportFile::end (report.html), the typed value handed over",
           [&] { report_of_typed.end(ending); });
  }
  std::printf("bench_run_end %s: %d repeats, report.html %zu bytes, calibration text %zu bytes\n",
              kept.c_str(), repeat, page_bytes, text.size());
  t.print();
  if (std::ifstream load("/proc/loadavg"); load) {
    std::string line;
    std::getline(load, line);
    std::printf("  load average: %s\n", line.c_str());
  }
  if (page_copy) {
    // The page of the run.json as kept (RunInfoFile::end above set its end to now): what two
    // builds make of the same run, to be compared byte for byte.
    fs::copy_file(kept / "run.json", dir / "run.json", fs::copy_options::overwrite_existing);
    RunEnding ending;
    ending.calibration.text = std::make_shared<const std::string>(text);
    ReportFile(dir).end(ending);
    fs::copy_file(dir / "report.html", *page_copy, fs::copy_options::overwrite_existing);
    std::printf("  report.html of the kept run.json: %s\n", page_copy->c_str());
  }
  fs::remove_all(dir);
  return 0;
}
