// calbench run | status | runs | pause | resume | abort | ack | report: the daemon's client.
#include <unistd.h>

#include <CLI/CLI.hpp>
#include <cmath>
#include <fstream>
#include <iostream>
#include <memory>
#include <nlohmann/json.hpp>

#include "calbench/calibration/result_json.hpp"
#include "calbench/jsonio/parse.hpp"
#include "client_options.hpp"
#include "commands.hpp"
#include "http_client.hpp"
#include "table.hpp"

namespace calbench::cli {

namespace {

using nlohmann::json;

json parse_body(const HttpResponse& r) {
  const json j = jsonio::parse_or_discarded(r.body);
  return j.is_discarded() ? json{{"error", r.body}} : j;
}

int report_http_error(const std::string& what, const HttpResponse& r) {
  const json j = parse_body(r);
  std::cerr << "calbench " << what << ": HTTP " << r.status << ": " << j.value("error", r.body)
            << "\n";
  return r.status == 400 || r.status == 404 ? exit_bad_input : exit_failure;
}

int exit_for_state(const std::string& state) {
  if (state == "completed") return exit_done;
  if (state == "aborted") return exit_aborted;
  return exit_run_failed;
}

void draw_progress(bool terminal, std::size_t done, std::size_t total, const json& step,
                   const json& eta) {
  const std::string eta_text =
      eta.is_number() ? std::to_string(long(std::lround(eta.get<double>()))) + " s" : "-";
  const std::string step_text = step.is_number() ? std::to_string(step.get<long>()) : "-";
  if (terminal) {
    const int width = 40;
    const int filled = total ? int(width * done / total) : 0;
    std::cout << "\r[" << std::string(std::size_t(filled), '#')
              << std::string(std::size_t(width - filled), '.') << "] " << done << "/" << total
              << " positions, step " << step_text << ", ETA " << eta_text << "   " << std::flush;
  } else {
    std::cout << "progress " << done << "/" << total << " step " << step_text << " eta " << eta_text
              << "\n"
              << std::flush;
  }
}

int print_calibration(const ApiClient& client, const std::string& id) {
  const HttpResponse r = client.get("/api/v1/runs/" + id + "/calibration");
  if (r.status != 200) {
    std::cout << "no calibration: " << parse_body(r).value("error", r.body) << "\n";
    return exit_done;
  }
  std::cout << calibration_table(calibration::calibration_from_json(jsonio::parse(r.body)));
  return exit_done;
}

struct RunOptions {
  ClientOptions client;
  std::string sequence;
  bool detach = false;
};

int run_run(const RunOptions& o) {
  std::ifstream in(o.sequence, std::ios::binary);
  if (!in) {
    std::cerr << "calbench run: " << o.sequence << ": cannot open the file for reading\n";
    return exit_bad_input;
  }
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  const ApiClient client(o.client.server, resolve_token(o.client));
  const HttpResponse r = client.post("/api/v1/runs", text);
  if (r.status == 400) {
    const json j = parse_body(r);
    std::cerr << "calbench run: " << o.sequence << ": " << j.value("error", "invalid") << "\n";
    for (const auto& e : j.value("errors", json::array()))
      std::cerr << "  " << o.sequence << ": " << e.value("pointer", "") << ": "
                << e.value("reason", "") << "\n";
    return exit_bad_input;
  }
  if (r.status != 201) return report_http_error("run", r);
  const std::string id = parse_body(r).at("id");
  std::cout << "run " << id << " started on " << client.url() << "\n";
  if (o.detach) return exit_done;

  const bool terminal = ::isatty(STDOUT_FILENO);
  std::string final_state;
  // Subscribe first, then look: a run that ends in between is still seen.
  client.follow_events([&](const std::string& type, const std::string& data) {
    const json e = jsonio::parse_or_discarded(data);
    if (e.is_discarded()) return true;
    if (final_state.empty() && type == "state" && e.value("run", "") != id) return true;
    if (type == "progress" && e.value("run", "") == id)
      draw_progress(terminal, e.value("done", 0u), e.value("total", 0u), e["step"], e["eta_s"]);
    if (type == "prompt" && e.value("run", "") == id)
      std::cout << (terminal ? "\n" : "") << "operator: " << e.value("message", "")
                << "  (calbench ack " << id << ")\n";
    if (type == "state" && e.value("run", "") == id) {
      const std::string s = e.value("state", "");
      if (s == "completed" || s == "aborted" || s == "failed" || s == "interrupted") {
        final_state = s;
        if (e.contains("error") && !e["error"].get<std::string>().empty())
          std::cerr << (terminal ? "\n" : "") << "calbench run: " << e["error"].get<std::string>()
                    << "\n";
        return false;
      }
    }
    return true;
  });
  if (terminal) std::cout << "\n";
  std::cout << "run " << id << " " << final_state << "\n";
  print_calibration(client, id);
  return exit_for_state(final_state);
}

struct SimpleOptions {
  ClientOptions client;
  std::string run;
  std::string output;
};

int run_status(const SimpleOptions& o) {
  const ApiClient client(o.client.server, resolve_token(o.client));
  std::string id = o.run;
  if (id.empty()) {
    const HttpResponse list = client.get("/api/v1/runs");
    if (list.status != 200) return report_http_error("status", list);
    const json runs = parse_body(list).value("runs", json::array());
    if (runs.empty()) {
      std::cout << "no runs\n";
      return exit_done;
    }
    id = runs.back().value("id", "");
  }
  const HttpResponse r = client.get("/api/v1/runs/" + id);
  if (r.status != 200) return report_http_error("status", r);
  std::cout << parse_body(r).dump(2) << "\n";
  return exit_done;
}

int run_runs(const SimpleOptions& o) {
  const ApiClient client(o.client.server, resolve_token(o.client));
  const HttpResponse r = client.get("/api/v1/runs");
  if (r.status != 200) return report_http_error("runs", r);
  for (const auto& run : parse_body(r).value("runs", json::array()))
    std::cout << run.value("id", "") << "  " << run.value("state", "") << "  "
              << run["progress"].value("done", 0) << "/" << run["progress"].value("total", 0)
              << "\n";
  return exit_done;
}

int run_control(const SimpleOptions& o, const std::string& action) {
  const ApiClient client(o.client.server, resolve_token(o.client));
  const HttpResponse r = client.post("/api/v1/runs/" + o.run + "/" + action, "");
  if (r.status / 100 != 2) return report_http_error(action, r);
  std::cout << action << " requested for run " << o.run << "\n";
  return exit_done;
}

int run_report(const SimpleOptions& o) {
  const ApiClient client(o.client.server, resolve_token(o.client));
  const HttpResponse r = client.get("/api/v1/runs/" + o.run + "/report");
  if (r.status != 200) return report_http_error("report", r);
  if (o.output.empty()) {
    std::cout << r.body;
    return exit_done;
  }
  std::ofstream out(o.output, std::ios::binary);
  out << r.body;
  if (!out) {
    std::cerr << "calbench report: cannot write " << o.output << "\n";
    return exit_failure;
  }
  std::cout << "report written to " << o.output << "\n";
  return exit_done;
}

// Runs a client call, turning connection and token problems into messages and exit codes.
template <class F>
int guarded(const char* name, F&& call) {
  try {
    return call();
  } catch (const ConnectionError& e) {
    std::cerr << "calbench " << name << ": " << e.what() << "\n";
    return exit_failure;
  } catch (const std::exception& e) {
    std::cerr << "calbench " << name << ": " << e.what() << "\n";
    return exit_bad_input;
  }
}

}  // namespace

void add_client_commands(CLI::App& app, int& exit_code) {
  {
    auto o = std::make_shared<RunOptions>();
    CLI::App* sub = app.add_subcommand("run", "submit a sequence to calbenchd and follow it");
    sub->add_option("SEQUENCE", o->sequence, "sequence file (calbench.sequence/1)")->required();
    sub->add_flag("--detach", o->detach, "print the run id and return");
    add_client_options(*sub, o->client);
    sub->callback([o, &exit_code] { exit_code = guarded("run", [&] { return run_run(*o); }); });
  }
  {
    auto o = std::make_shared<SimpleOptions>();
    CLI::App* sub =
        app.add_subcommand("status", "a run's state and progress (default: the latest run)");
    sub->add_option("RUN", o->run, "run id");
    add_client_options(*sub, o->client);
    sub->callback(
        [o, &exit_code] { exit_code = guarded("status", [&] { return run_status(*o); }); });
  }
  {
    auto o = std::make_shared<SimpleOptions>();
    CLI::App* sub = app.add_subcommand("runs", "every run in the daemon's data directory");
    add_client_options(*sub, o->client);
    sub->callback([o, &exit_code] { exit_code = guarded("runs", [&] { return run_runs(*o); }); });
  }
  for (const char* action : {"pause", "resume", "abort", "ack"}) {
    auto o = std::make_shared<SimpleOptions>();
    CLI::App* sub = app.add_subcommand(action, std::string(action) + " a run");
    sub->add_option("RUN", o->run, "run id")->required();
    add_client_options(*sub, o->client);
    const std::string name = action;
    sub->callback([o, name, &exit_code] {
      exit_code = guarded(name.c_str(), [&] { return run_control(*o, name); });
    });
  }
  {
    auto o = std::make_shared<SimpleOptions>();
    CLI::App* sub = app.add_subcommand("report", "a run's report.html");
    sub->add_option("RUN", o->run, "run id")->required();
    sub->add_option("--output", o->output, "write it here instead of standard output");
    add_client_options(*sub, o->client);
    sub->callback(
        [o, &exit_code] { exit_code = guarded("report", [&] { return run_report(*o); }); });
  }
}

}  // namespace calbench::cli
