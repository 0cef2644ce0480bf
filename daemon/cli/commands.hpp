// The calbench client's subcommands. Each returns the process exit code (docs/cli.md "Exit codes").
#pragma once

#include <string>

namespace CLI {
class App;
}

namespace calbench::cli {

inline constexpr int exit_done = 0;
inline constexpr int exit_failure = 1;  // could not write an output file, internal error
inline constexpr int exit_bad_input = 2;
inline constexpr int exit_run_failed = 3;
inline constexpr int exit_aborted = 4;
// `pause` of a run that is already paused: nothing was done (not an error, not a success).
inline constexpr int exit_nothing_to_do = 5;
inline constexpr int exit_not_ready = 3;  // `bench`: the bench is not ready (the table says why)

// Registers the subcommand on `app`; the callback stores the exit code in `exit_code`.
void add_calibrate_command(CLI::App& app, int& exit_code);
void add_apply_command(CLI::App& app, int& exit_code);
// run, status, runs, pause, resume, abort, ack, report: talk to calbenchd.
void add_client_commands(CLI::App& app, int& exit_code);
// replay RUN_DIR: rerun a recorded run against the simulator in replay mode and compare.
void add_replay_command(CLI::App& app, int& exit_code);
// bench [--config BENCH.json [--probe]]: the bench's instruments, serial ports and problems.
void add_bench_command(CLI::App& app, int& exit_code);
// records rebuild DIR: the record store's runs recorded again from the run directories.
void add_records_command(CLI::App& app, int& exit_code);
// dut add|show|list, asset add|show|list, certificate issue|reissue|show, history SERIAL: the
// lab's records in calbenchd's record store (records_registry.cpp, records_history.cpp).
void add_lab_record_commands(CLI::App& app, int& exit_code);
void add_history_command(CLI::App& app, int& exit_code);

}  // namespace calbench::cli
