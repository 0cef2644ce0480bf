// calbench dut add|show|list, asset add|show|list, certificate issue|reissue|show: the lab's
// records in calbenchd's record store (docs/cli.md "The lab's records"), over its HTTP API
// (docs/http-api.md "Lab records").
#include <CLI/CLI.hpp>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "calbench/jsonio/parse.hpp"
#include "client_options.hpp"
#include "commands.hpp"
#include "records_client.hpp"

namespace calbench::cli {

namespace {

using nlohmann::json;

constexpr const char* records_exits =
    "\nExit codes:\n"
    "  0  done\n"
    "  1  calbenchd cannot be reached, or it refused the request (409: the serial or asset\n"
    "     number is registered already, the run did not complete or has a certificate;\n"
    "     503: calbenchd has no record store open)\n"
    "  2  bad input: a field and why (400), an unknown DUT, asset, certificate or run (404), no\n"
    "     readable API token\n"
    "\nEnvironment: CALBENCH_SERVER, CALBENCH_DATA_DIR, CALBENCH_TOKEN as for `calbench run`\n"
    "(a flag wins over the environment).\n";

// A leaf subcommand talking to calbenchd: its client flags, its help, and its callback's exit code.
template <class Options>
CLI::App* add_leaf(CLI::App& parent, const std::string& name, const std::string& sentence,
                   const std::string& example, int& exit_code, std::shared_ptr<Options> options,
                   std::function<int(const Options&)> command) {
  CLI::App* sub = parent.add_subcommand(name, sentence);
  add_client_options(*sub, options->client);
  sub->footer("\nExample:\n  " + example + "\n" + records_exits);
  const std::string what = parent.get_name() + " " + name;
  sub->callback([options, command, what, &exit_code] {
    exit_code = run_records_command(what, [&] { return command(*options); });
  });
  return sub;
}

// --- DUTs ----------------------------------------------------------------------------------

struct DutOptions {
  ClientOptions client;
  std::string serial, manufacturer, model, owner, customer, notes;
};

void print_dut(const json& d) {
  std::cout << "DUT " << text_of(d, "serial") << "\n";
  for (const char* key : {"manufacturer", "model", "owner", "customer", "notes", "registered"})
    if (const std::string v = text_of(d, key); !v.empty())
      std::cout << "  " << key << ": " << v << "\n";
}

int dut_add(const DutOptions& o) {
  const ApiClient client = connect_client(o.client);
  json body = {{"serial", o.serial}, {"manufacturer", o.manufacturer}, {"model", o.model},
               {"owner", o.owner},   {"customer", o.customer},         {"notes", o.notes}};
  const HttpResponse r = client.post("/api/v1/duts", body.dump());
  require_success("dut add", r);
  std::cout << "registered ";
  print_dut(records_body(r));
  return exit_done;
}

int dut_show(const DutOptions& o) {
  const ApiClient client = connect_client(o.client);
  const HttpResponse r = client.get("/api/v1/duts/" + path_escaped(o.serial));
  require_success("dut show", r);
  const json d = records_body(r);
  print_dut(d);
  const json runs = d.value("runs", json::array());
  std::cout << "  runs: " << runs.size()
            << (runs.empty() ? "\n" : " (calbench history " + o.serial + ")\n");
  std::vector<std::vector<std::string>> rows;
  for (const json& run : runs)
    rows.push_back({text_of(run, "ended").substr(0, 10), text_of(run, "run"), text_of(run, "bench"),
                    text_of(run, "state")});
  if (!rows.empty()) std::cout << text_table({"date", "run", "bench", "state"}, rows);
  return exit_done;
}

int dut_list(const DutOptions& o) {
  const ApiClient client = connect_client(o.client);
  const HttpResponse r = client.get("/api/v1/duts");
  require_success("dut list", r);
  std::vector<std::vector<std::string>> rows;
  for (const json& d : records_body(r).value("duts", json::array()))
    rows.push_back({text_of(d, "serial"), text_of(d, "manufacturer"), text_of(d, "model"),
                    text_of(d, "owner"), text_of(d, "customer"),
                    text_of(d, "registered").substr(0, 10)});
  if (rows.empty()) {
    std::cout << "no DUT is registered (calbench dut add SERIAL registers one)\n";
    return exit_done;
  }
  std::cout << text_table({"serial", "manufacturer", "model", "owner", "customer", "registered"},
                          rows);
  return exit_done;
}

void add_dut_commands(CLI::App& app, int& exit_code) {
  CLI::App* dut =
      app.add_subcommand("dut", "Devices under test in the lab's record store: add, show, list.");
  dut->require_subcommand(1);
  {
    auto o = std::make_shared<DutOptions>();
    CLI::App* add = add_leaf<DutOptions>(
        *dut, "add", "Registers a device under test; its serial is unique across the lab.",
        "calbench dut add SN-0042 --manufacturer Acme --model ACC-3 --customer \"Lab B\"",
        exit_code, o, dut_add);
    add->add_option("SERIAL", o->serial, "the device's serial number")->required();
    add->add_option("--manufacturer", o->manufacturer, "who made it");
    add->add_option("--model", o->model, "its model");
    add->add_option("--owner", o->owner, "who owns it");
    add->add_option("--customer", o->customer, "for whom it is calibrated");
    add->add_option("--notes", o->notes, "anything else");
  }
  {
    auto o = std::make_shared<DutOptions>();
    add_leaf<DutOptions>(*dut, "show", "Shows a device under test and its runs.",
                         "calbench dut show SN-0042", exit_code, o, dut_show)
        ->add_option("SERIAL", o->serial, "the device's serial number")
        ->required();
  }
  add_leaf<DutOptions>(*dut, "list", "Lists every device under test of the lab, by serial.",
                       "calbench dut list", exit_code, std::make_shared<DutOptions>(), dut_list);
}

// --- assets --------------------------------------------------------------------------------

struct AssetOptions {
  ClientOptions client;
  std::string number, kind, manufacturer, model, serial, certificate, issued, due, notes;
  std::string stated_uncertainty_file;
  bool replace = false;
};

std::string due_status(const json& a) {
  if (!a.contains("days_to_due") || !a["days_to_due"].is_number_integer()) return "";
  const long days = a["days_to_due"].get<long>();
  if (days < 0) return "PAST DUE (" + std::to_string(-days) + " days)";
  if (days == 0) return "due today";
  return "due in " + std::to_string(days) + " days";
}

void print_asset(const json& a) {
  std::cout << "asset " << text_of(a, "asset_number") << " (" << text_of(a, "kind") << ")\n";
  for (const char* key : {"manufacturer", "model", "serial", "certificate_number", "issued_date",
                          "due_date", "notes"})
    if (const std::string v = text_of(a, key); !v.empty())
      std::cout << "  " << key << ": " << v << "\n";
  if (const std::string status = due_status(a); !status.empty())
    std::cout << "  calibration: " << status << "\n";
  if (a.contains("stated_uncertainty") && !a["stated_uncertainty"].is_null())
    std::cout << "  stated_uncertainty: " << a["stated_uncertainty"].dump() << "\n";
}

int asset_add(const AssetOptions& o) {
  json body = {
      {"asset_number", o.number}, {"kind", o.kind},     {"manufacturer", o.manufacturer},
      {"model", o.model},         {"serial", o.serial}, {"certificate_number", o.certificate},
      {"issued_date", o.issued},  {"due_date", o.due},  {"notes", o.notes}};
  if (o.issued.empty()) body.erase("issued_date");
  if (!o.stated_uncertainty_file.empty()) {
    std::ifstream in(o.stated_uncertainty_file);
    if (!in) throw std::runtime_error(o.stated_uncertainty_file + ": cannot be read");
    try {
      body["stated_uncertainty"] = jsonio::parse(in);
    } catch (const jsonio::JsonInputError& e) {
      throw std::runtime_error(o.stated_uncertainty_file + ":" + e.located());
    }
  }
  const ApiClient client = connect_client(o.client);
  const HttpResponse r = o.replace
                             ? client.put("/api/v1/assets/" + path_escaped(o.number), body.dump())
                             : client.post("/api/v1/assets", body.dump());
  require_success("asset add", r);
  std::cout << (r.status == 201 ? "registered " : "replaced ");
  print_asset(records_body(r));
  return exit_done;
}

int asset_show(const AssetOptions& o) {
  const ApiClient client = connect_client(o.client);
  const HttpResponse r = client.get("/api/v1/assets/" + path_escaped(o.number));
  require_success("asset show", r);
  print_asset(records_body(r));
  return exit_done;
}

int asset_list(const AssetOptions& o) {
  const ApiClient client = connect_client(o.client);
  const HttpResponse r = client.get("/api/v1/assets");
  require_success("asset list", r);
  std::vector<std::vector<std::string>> rows;
  for (const json& a : records_body(r).value("assets", json::array()))
    rows.push_back({text_of(a, "asset_number"), text_of(a, "kind"),
                    text_of(a, "manufacturer") + " " + text_of(a, "model"), text_of(a, "serial"),
                    text_of(a, "certificate_number"), text_of(a, "issued_date"),
                    text_of(a, "due_date"), due_status(a)});
  if (rows.empty()) {
    std::cout << "no asset is registered (calbench asset add NUMBER registers one)\n";
    return exit_done;
  }
  std::cout << text_table(
      {"asset", "kind", "instrument", "serial", "certificate", "issued", "due", "calibration"},
      rows);
  return exit_done;
}

void add_asset_commands(CLI::App& app, int& exit_code) {
  CLI::App* asset = app.add_subcommand(
      "asset",
      "Reference equipment (meters, stages, sensors) and its calibration: add, show, list.");
  asset->require_subcommand(1);
  {
    auto o = std::make_shared<AssetOptions>();
    CLI::App* add = add_leaf<AssetOptions>(
        *asset, "add",
        "Registers a piece of reference equipment with its certificate and due date (--replace: "
        "replaces one registered already).",
        "calbench asset add LAB-DMM-07 --kind meter --manufacturer Agilent --model 34401A "
        "--certificate C-2026-311 --issued 2026-03-01 --due 2027-03-01",
        exit_code, o, asset_add);
    add->add_option("NUMBER", o->number, "the lab's asset number")->required();
    add->add_option("--kind", o->kind, "meter, stage or environment")
        ->required()
        ->check(CLI::IsMember({"meter", "stage", "environment"}));
    add->add_option("--due", o->due, "the calibration's due date, YYYY-MM-DD")->required();
    add->add_option("--issued", o->issued, "its certificate's date of issue, YYYY-MM-DD");
    add->add_option("--certificate", o->certificate, "its calibration certificate's number");
    add->add_option("--manufacturer", o->manufacturer, "who made it");
    add->add_option("--model", o->model, "its model");
    add->add_option("--serial", o->serial, "its serial number");
    add->add_option("--notes", o->notes, "anything else");
    add->add_option("--stated-uncertainty", o->stated_uncertainty_file,
                    "a JSON file {\"source\", \"terms\"}: the certificate's stated uncertainty "
                    "(docs/file-formats.md)");
    add->add_flag("--replace", o->replace, "replace the asset if it is registered already");
  }
  {
    auto o = std::make_shared<AssetOptions>();
    add_leaf<AssetOptions>(*asset, "show", "Shows a piece of reference equipment.",
                           "calbench asset show LAB-DMM-07", exit_code, o, asset_show)
        ->add_option("NUMBER", o->number, "the lab's asset number")
        ->required();
  }
  add_leaf<AssetOptions>(
      *asset, "list", "Lists the lab's reference equipment with due dates (past due marked).",
      "calbench asset list", exit_code, std::make_shared<AssetOptions>(), asset_list);
}

// --- certificates --------------------------------------------------------------------------

struct CertificateOptions {
  ClientOptions client;
  std::string run, bench, number, signatory, reason;
};

void print_certificate(const json& c) {
  std::cout << "certificate " << text_of(c, "number") << ": run " << text_of(c, "run")
            << " of bench " << text_of(c, "bench") << ", DUT " << text_of(c, "dut") << "\n";
  std::vector<std::vector<std::string>> rows;
  for (const json& r : c.value("revisions", json::array()))
    rows.push_back({std::to_string(r.value("revision", 0)), text_of(r, "issued"),
                    text_of(r, "signatory"), text_of(r, "reason")});
  std::cout << text_table({"revision", "issued", "signatory", "reason"}, rows);
}

int certificate_issue(const CertificateOptions& o) {
  const ApiClient client = connect_client(o.client);
  json body = {{"run", o.run}, {"signatory", o.signatory}};
  if (!o.bench.empty()) body["bench"] = o.bench;
  const HttpResponse r = client.post("/api/v1/certificates", body.dump());
  require_success("certificate issue", r);
  std::cout << "issued ";
  print_certificate(records_body(r));
  return exit_done;
}

int certificate_reissue(const CertificateOptions& o) {
  const ApiClient client = connect_client(o.client);
  const HttpResponse r =
      client.post("/api/v1/certificates/" + path_escaped(o.number) + "/revisions",
                  json{{"signatory", o.signatory}, {"reason", o.reason}}.dump());
  require_success("certificate reissue", r);
  std::cout << "re-issued ";
  print_certificate(records_body(r));
  return exit_done;
}

int certificate_show(const CertificateOptions& o) {
  const ApiClient client = connect_client(o.client);
  const HttpResponse r = client.get("/api/v1/certificates/" + path_escaped(o.number));
  require_success("certificate show", r);
  print_certificate(records_body(r));
  return exit_done;
}

void add_certificate_commands(CLI::App& app, int& exit_code) {
  CLI::App* certificate =
      app.add_subcommand("certificate", "Numbered calibration certificates: issue, reissue, show.");
  certificate->require_subcommand(1);
  {
    auto o = std::make_shared<CertificateOptions>();
    CLI::App* issue = add_leaf<CertificateOptions>(
        *certificate, "issue",
        "Issues a certificate (revision 1, a number unique across the lab) for a completed run.",
        "calbench certificate issue 20261224T101500Z-1a2b --signatory \"A. Metrologist\"",
        exit_code, o, certificate_issue);
    issue->add_option("RUN", o->run, "the run's id (as calbench runs lists it)")->required();
    issue->add_option("--signatory", o->signatory, "who authorizes the certificate")->required();
    issue->add_option("--bench", o->bench,
                      "the run's bench, for a run of another bench of the lab (default: "
                      "calbenchd's own)");
  }
  {
    auto o = std::make_shared<CertificateOptions>();
    CLI::App* reissue = add_leaf<CertificateOptions>(
        *certificate, "reissue",
        "Re-issues a certificate: its next revision, with the reason; every earlier revision is "
        "kept.",
        "calbench certificate reissue CB-2026-000001 --signatory \"A. Metrologist\" --reason "
        "\"customer's address corrected\"",
        exit_code, o, certificate_reissue);
    reissue->add_option("NUMBER", o->number, "the certificate's number")->required();
    reissue->add_option("--signatory", o->signatory, "who authorizes the revision")->required();
    reissue->add_option("--reason", o->reason, "why it is re-issued")->required();
  }
  {
    auto o = std::make_shared<CertificateOptions>();
    add_leaf<CertificateOptions>(
        *certificate, "show", "Shows a certificate with every revision, oldest first.",
        "calbench certificate show CB-2026-000001", exit_code, o, certificate_show)
        ->add_option("NUMBER", o->number, "the certificate's number")
        ->required();
  }
}

}  // namespace

void add_lab_record_commands(CLI::App& app, int& exit_code) {
  add_dut_commands(app, exit_code);
  add_asset_commands(app, exit_code);
  add_certificate_commands(app, exit_code);
  add_history_command(app, exit_code);
}

}  // namespace calbench::cli
