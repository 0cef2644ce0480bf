// calbench records rebuild DIR: the record store's runs made again from the run directories (the
// journals' derived files are the source of truth; docs/operations.md "Rebuilding the store").
#include <CLI/CLI.hpp>
#include <algorithm>
#include <filesystem>
#include <iostream>
#include <set>

#include "calbench/instruments/bench_config.hpp"
#include "calbench/store/record_store.hpp"
#include "commands.hpp"
#include "run/store_sink.hpp"
#include "run/stored_run.hpp"

namespace calbench::cli {

namespace fs = std::filesystem;

namespace {

struct RebuildOptions {
  std::string data_dir, store, config, bench;
};

// The run directories under DIR/runs (or DIR itself when it holds the runs), oldest first.
std::vector<fs::path> run_directories(const fs::path& runs) {
  std::vector<fs::path> out;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(runs, ec))
    if (entry.is_directory(ec) && daemon::recordable_run_directory(entry.path()))
      out.push_back(entry.path());
  std::sort(out.begin(), out.end());
  return out;
}

int rebuild(const RebuildOptions& o) {
  const fs::path data_dir = o.data_dir;
  if (!fs::is_directory(data_dir)) {
    std::cerr << "calbench records rebuild: " << o.data_dir << ": not a directory\n";
    return exit_bad_input;
  }
  const fs::path runs = fs::is_directory(data_dir / "runs") ? data_dir / "runs" : data_dir;
  std::optional<instruments::BenchConfig> bench;
  if (!o.config.empty()) {
    try {
      bench = instruments::load_bench_config(o.config);
    } catch (const std::exception& e) {
      std::cerr << "calbench records rebuild: " << e.what() << "\n";
      return exit_bad_input;
    }
  }
  const std::string given = !o.store.empty() ? o.store : bench ? bench->store.value_or("") : "";
  const std::string location = daemon::store_location_for(given, data_dir);
  const std::string fallback_bench =
      !o.bench.empty() ? o.bench : daemon::bench_id_of(bench ? bench->name : std::string());

  // Every run first, so that a directory that cannot be read stops nothing half-done.
  std::vector<store::StoredRun> stored;
  std::vector<std::string> unreadable;
  const std::vector<fs::path> dirs = run_directories(runs);
  for (const fs::path& dir : dirs) {
    try {
      stored.push_back(daemon::stored_run_from_directory(dir, fallback_bench));
    } catch (const std::exception& e) {
      unreadable.push_back(dir.filename().string() + ": " + e.what());
    }
  }
  std::set<std::string> benches{fallback_bench};
  for (const store::StoredRun& run : stored) benches.insert(run.bench_id);

  std::unique_ptr<store::RecordStore> s;
  try {
    s = store::open_record_store(location);
    for (const std::string& b : benches) s->forget_runs(b);
  } catch (const store::StoreError& e) {
    std::cerr << "calbench records rebuild: the record store "
              << daemon::store_location_shown(location) << ": " << e.what() << "\n";
    return e.kind() == store::StoreError::Kind::bad_location ? exit_bad_input : exit_failure;
  }
  std::size_t recorded = 0;
  for (const store::StoredRun& run : stored) {
    try {
      s->record_run(run);
      ++recorded;
    } catch (const store::StoreError& e) {
      unreadable.push_back(run.run_id + ": " + e.what());
      if (e.kind() == store::StoreError::Kind::unreachable) break;
    }
  }
  std::string bench_list;
  for (const std::string& b : benches) bench_list += (bench_list.empty() ? "" : ", ") + b;
  std::cout << "rebuilt the runs of " << bench_list << " in " << s->location() << ": " << recorded
            << " of " << dirs.size() << " run directories recorded\n";
  for (const std::string& why : unreadable) std::cerr << "not recorded: " << why << "\n";
  return unreadable.empty() ? exit_done : exit_failure;
}

}  // namespace

void add_records_command(CLI::App& app, int& exit_code) {
  auto options = std::make_shared<RebuildOptions>();
  CLI::App* records = app.add_subcommand("records", "The record store of the runs");
  records->require_subcommand(1);
  // The store's options belong to every records subcommand: given before or after its name.
  records->fallthrough();
  records->add_option("--store", options->store,
                      "the record store (default: the bench config's store, else "
                      "DIR/records.sqlite)");
  records->add_option("--config", options->config,
                      "the bench config: its store and its name (the bench's identity)");
  records->add_option("--bench", options->bench,
                      "the bench's identity for runs whose run.json names none (default: the "
                      "config's name, else the host name)");
  CLI::App* sub = records->add_subcommand(
      "rebuild",
      "Forgets the store's runs of the bench(es) whose run directories are in DIR and records "
      "every run directory again: the same content as the daemon recorded (DUTs, assets and "
      "certificates are kept).");
  sub->add_option("DIR", options->data_dir, "calbenchd's data directory (its runs/ inside)")
      ->required();
  sub->footer(
      "\nExample:\n  calbench records rebuild /var/lib/calbench --config /etc/calbench/bench.json\n"
      "\nExit codes:\n  0  every run directory was recorded\n"
      "  1  the store cannot be reached, or a run directory could not be recorded (each is "
      "named)\n  2  bad input: DIR is not a directory, the bench config or the store location is "
      "wrong\n");
  sub->callback([options, &exit_code] { exit_code = rebuild(*options); });
}

}  // namespace calbench::cli
