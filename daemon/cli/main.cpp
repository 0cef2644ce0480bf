// calbench: the command-line client. `calibrate` and `apply` work offline on a readings CSV.
#include <CLI/CLI.hpp>

#include "commands.hpp"

int main(int argc, char** argv) {
  CLI::App app{"calbench: multiposition (tumble) calibration of accelerometers"};
  app.set_version_flag("--version", std::string("calbench ") + CALBENCH_VERSION);
  app.require_subcommand(1);
  int exit_code = calbench::cli::exit_done;
  calbench::cli::add_calibrate_command(app, exit_code);
  calbench::cli::add_apply_command(app, exit_code);
  calbench::cli::add_client_commands(app, exit_code);
  calbench::cli::add_replay_command(app, exit_code);
  try {
    app.parse(argc, argv);
  } catch (const CLI::ParseError& e) {
    const int code = app.exit(e);
    return code == 0 ? 0 : calbench::cli::exit_bad_input;
  }
  return exit_code;
}
