// `calbench history SERIAL`: a DUT's calibrations as a table (tables/history_table.hpp).
#include <CLI/CLI.hpp>
#include <iostream>
#include <memory>

#include "client_options.hpp"
#include "commands.hpp"
#include "history_table.hpp"
#include "records_client.hpp"

namespace calbench::cli {

using nlohmann::json;

namespace {

struct HistoryOptions {
  ClientOptions client;
  std::string serial;
  bool json_output = false;
};

int history(const HistoryOptions& o) {
  const ApiClient client = connect_client(o.client);
  const std::string target = "/api/v1/duts/" + path_escaped(o.serial) + "/history";
  if (o.json_output) {
    const HttpResponse r = client.get(target);
    require_success("history", r);
    std::cout << records_body(r).dump(2) << "\n";
    return exit_done;
  }
  // calbenchd lays the table out itself (the same text as from the JSON, with neither written
  // nor parsed); from a daemon that answers JSON all the same, the table of the JSON.
  const HttpResponse r = client.get(target, "text/plain");
  require_success("history", r);
  if (r.is_media_type("text/plain"))
    std::cout << r.body;
  else
    std::cout << tables::history_table(records_body(r));
  return exit_done;
}

}  // namespace

void add_history_command(CLI::App& app, int& exit_code) {
  auto o = std::make_shared<HistoryOptions>();
  CLI::App* sub = app.add_subcommand(
      "history",
      "Every calibration of a device under test with its bias and scale factor per axis +/- U, "
      "their drift per year +/- u, and the latest calibration's E_n against the previous one.");
  add_client_options(*sub, o->client);
  sub->add_option("SERIAL", o->serial, "the device's serial number")->required();
  sub->add_flag("--json", o->json_output,
                "print the history as the API gives it (GET /api/v1/duts/SERIAL/history)");
  sub->footer(
      "\nExample:\n  calbench history SN-0042\n"
      "\nExit codes:\n  0  done (whether or not the calibrations agree)\n"
      "  1  calbenchd cannot be reached (503: it has no record store open)\n"
      "  2  bad input: an unknown DUT (404), no readable API token\n"
      "\nEnvironment: CALBENCH_SERVER, CALBENCH_DATA_DIR, CALBENCH_TOKEN as for `calbench run`.\n");
  sub->callback(
      [o, &exit_code] { exit_code = run_records_command("history", [&] { return history(*o); }); });
}

}  // namespace calbench::cli
