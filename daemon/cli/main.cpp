// calbench: the command-line client. `calibrate` and `apply` work offline on a readings CSV.
#include <CLI/CLI.hpp>
#include <string>

#include "commands.hpp"

namespace {

// What each subcommand's --help says: one sentence, an example, its exit codes (docs/cli.md "Exit
// codes"); in one place so that every subcommand has them.
struct CommandHelp {
  const char* name;
  const char* sentence;
  const char* example;
  const char* exit_codes;
  const char* notes = "";
  const char* more_notes = "";
};

constexpr const char* client_exits =
    "  0  done\n"
    "  1  calbenchd cannot be reached (\"cannot reach calbenchd at URL\"), or it refused the "
    "request\n"
    "  2  bad input: no readable API token (once calbenchd answers), an unknown run (404), a\n"
    "     RUN prefix that no run's id or more than one starts with\n";

constexpr const char* run_argument_notes =
    "\nRUN: a run id or a unique prefix of one (20260101T1200); without it, the current run:\n"
    "  the one on the bench, else the latest.\n";

constexpr const char* progress_notes =
    "\nProgress line (redrawn on a terminal, else a plain line per position):\n"
    "  progress 12/108 positions, measuring, step 2 (sweep), X 110 deg, ETA 95 s\n"
    "  positions done/planned; the state (homing, moving, settling, measuring, paused, waiting\n"
    "  for the operator); the step it is in: N is its index in the file's \"steps\" (the JSON\n"
    "  pointer /steps/N, 0-based), with its type; axis and angle of the last measured position.\n";

const CommandHelp command_help[] = {
    {"calibrate",
     "Calibrates offline from a readings CSV: the paper's constants, the tumble fit, the matrix "
     "and norm models.",
     "calbench calibrate calibration/data/paper-example.csv --json cal.json",
     "  0  done\n  1  the --json file cannot be written\n"
     "  2  bad input: FILE:LINE:COLUMN: reason, or the method and why it cannot run\n"},
    {"apply",
     "Writes the calibrated specific force in g for every row of a readings CSV, by every method "
     "in a calibration JSON.",
     "calbench apply --calibration cal.json readings.csv --output accel.csv",
     "  0  done\n  1  the output file cannot be written\n"
     "  2  bad input: FILE:LINE:COLUMN: reason, or the calibration JSON's field\n"},
    {"run",
     "Submits a sequence to calbenchd, follows the run to its end and prints the calibration.",
     "calbench run sequences/paper-3axis.json --server http://127.0.0.1:8470",
     "  0  the campaign completed (with --detach: it was accepted, or queued)\n"
     "  1  calbenchd cannot be reached, was lost while following, or refused the run (409: "
     "another campaign runs and no --queue, or the queue is full)\n"
     "  2  bad input: the file, the JSON pointer and why; no readable API token\n"
     "  3  the campaign failed, or was interrupted (calbenchd stopped: it prints\n"
     "     `calbench resume RUN`)\n"
     "  4  the campaign was aborted\n",
     progress_notes},
    {"status", "Prints the state and progress of a run as JSON (default: the current run).",
     "calbench status 20260101T120000Z-1a2b", client_exits, run_argument_notes},
    {"runs",
     "Lists every run of the daemon, newest first, one line each: id, state, positions "
     "done/total (queued runs: their place in the queue).",
     "calbench runs --data-dir /var/lib/calbench", client_exits},
    {"pause", "Pauses a run after the position being measured.", "calbench pause 20260101T1200",
     "  0  the pause was requested\n"
     "  1  calbenchd cannot be reached, or it refused the request (409: the run is not running)\n"
     "  2  bad input: no readable API token (once calbenchd answers), an unknown run (404), a\n"
     "     RUN prefix that no run's id or more than one starts with\n"
     "  5  the run is paused already: nothing was done\n",
     run_argument_notes},
    {"resume",
     "Continues a paused or interrupted run and follows it like `run` (after a SIGTERM or a "
     "crash of calbenchd: homing first, no position measured twice).",
     "calbench resume 20260101T120000Z-1a2b",
     "  0  the campaign completed (with --detach: the resume was accepted)\n"
     "  1  calbenchd cannot be reached or was lost, or the run cannot be resumed (409)\n"
     "  2  bad input: an unknown run (404) or RUN prefix, no readable API token\n"
     "  3  the campaign failed, or was interrupted again\n"
     "  4  the campaign was aborted\n",
     progress_notes, run_argument_notes},
    {"abort",
     "Aborts a run: the stages park and the run ends as aborted; a queued run is removed from "
     "the queue.",
     "calbench abort 20260101T120000Z-1a2b", client_exits, run_argument_notes},
    {"ack", "Acknowledges the operator prompt a run waits at, so that it goes on.",
     "calbench ack 20260101T120000Z-1a2b", client_exits, run_argument_notes},
    {"report", "Writes a run's report.html to standard output or to --output.",
     "calbench report 20260101T120000Z-1a2b --output report.html",
     "  0  done\n  1  calbenchd cannot be reached, or --output cannot be written\n"
     "  2  bad input: an unknown run (404) or RUN prefix, no readable API token\n"},
    {"bench",
     "Shows whether the bench is ready for a run: every instrument's identity, connection, stage "
     "position and alarm, the serial ports present and what is wrong in the bench config.",
     "calbench bench    (or, without calbenchd: calbench bench --config bench.json --probe)",
     "  0  ready: every instrument answers, nothing wrong in the config (with --config and no\n"
     "     --probe: the config has no error)\n"
     "  1  calbenchd cannot be reached\n"
     "  2  bad input: the bench config's file, pointer and why; no readable API token\n"
     "  3  not ready: an instrument does not answer or is in alarm, or the config names a serial\n"
     "     port that is missing or not accessible (the table says which)\n"},
    {"replay",
     "Reruns a recorded run against calbench-sim in replay mode on private loopback ports and "
     "compares readings.csv and calibration.json with the recording.",
     "calbench replay /var/lib/calbench/runs/20260101T120000Z-1a2b",
     "  0  the rerun is identical\n  1  the rerun differs (the first difference is printed)\n"
     "  2  bad input: RUN_DIR is not a complete run directory\n"},
    {"records",
     "Rebuilds the record store's runs from the run directories of calbenchd's data directory "
     "(records rebuild DIR), with the same content as the daemon recorded.",
     "calbench records rebuild /var/lib/calbench --config /etc/calbench/bench.json",
     "  0  every run directory was recorded\n"
     "  1  the store cannot be reached, or a run directory could not be recorded (each is "
     "named)\n"
     "  2  bad input: DIR is not a directory, the bench config or the store location is wrong\n"},
    {"dut", "Devices under test in the lab's record store: add, show, list.",
     "calbench dut add SN-1234 --manufacturer Acme --model ACC-3",
     "  0  done\n"
     "  1  calbenchd cannot be reached, the store is away (503), or the thing exists already or "
     "cannot be done now (409: the message says why)\n"
     "  2  bad input: a malformed argument, or an unknown serial, asset, run or certificate "
     "(400, 404)\n"},
    {"asset", "Reference equipment with its own calibration certificate: add, show, list.",
     "calbench asset add A-101 --kind meter --due 2027-06-30",
     "  0  done\n"
     "  1  calbenchd cannot be reached, the store is away (503), or the thing exists already or "
     "cannot be done now (409: the message says why)\n"
     "  2  bad input: a malformed argument, or an unknown serial, asset, run or certificate "
     "(400, 404)\n"},
    {"certificate", "Numbered calibration certificates of completed runs: issue, reissue, show.",
     "calbench certificate issue 20260101T120000Z-1a2b --signatory \"J. Smith\"",
     "  0  done\n"
     "  1  calbenchd cannot be reached, the store is away (503), or the thing exists already or "
     "cannot be done now (409: the message says why)\n"
     "  2  bad input: a malformed argument, or an unknown serial, asset, run or certificate "
     "(400, 404)\n"},
    {"history", "Every calibration of one device under test with its drift per year and E_n.",
     "calbench history SN-1234",
     "  0  done\n"
     "  1  calbenchd cannot be reached, the store is away (503), or the thing exists already or "
     "cannot be done now (409: the message says why)\n"
     "  2  bad input: a malformed argument, or an unknown serial, asset, run or certificate "
     "(400, 404)\n"},
};

constexpr const char* environment_help =
    "\nEnvironment (a flag wins over the environment, the environment over the default):\n"
    "  CALBENCH_SERVER    the daemon's URL, as --server (default http://127.0.0.1:8470)\n"
    "  CALBENCH_DATA_DIR  the daemon's data directory, as --data-dir (default /var/lib/calbench)\n"
    "  CALBENCH_TOKEN     the API token, when no --token-file is given (else DIR/token)\n";

void describe_commands(CLI::App& app) {
  for (const CommandHelp& h : command_help) {
    CLI::App* sub = app.get_subcommand(h.name);
    const bool client = sub->get_option_no_throw("--server") != nullptr;
    sub->description(h.sentence);
    sub->footer(std::string(h.notes) + h.more_notes + "\nExample:\n  " + h.example +
                "\n\nExit codes:\n" + h.exit_codes + (client ? environment_help : ""));
  }
}

}  // namespace

int main(int argc, char** argv) {
  CLI::App app{"calbench: multiposition (tumble) calibration of accelerometers"};
  app.set_version_flag("--version", std::string("calbench ") + CALBENCH_VERSION);
  app.require_subcommand(1);
  app.footer(environment_help);
  int exit_code = calbench::cli::exit_done;
  calbench::cli::add_calibrate_command(app, exit_code);
  calbench::cli::add_apply_command(app, exit_code);
  calbench::cli::add_client_commands(app, exit_code);
  calbench::cli::add_replay_command(app, exit_code);
  calbench::cli::add_bench_command(app, exit_code);
  calbench::cli::add_records_command(app, exit_code);
  calbench::cli::add_lab_record_commands(app, exit_code);
  describe_commands(app);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : calbench::cli::exit_bad_input;
  }
  return exit_code;
}
