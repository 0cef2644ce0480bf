// What the lab's records commands (dut, asset, certificate, history) share: running a request
// to calbenchd with its errors as messages and exit codes (docs/cli.md "Exit codes"), a path
// segment escaped; the text tables they print (text_table.hpp).
#pragma once

#include <functional>
#include <nlohmann/json.hpp>
#include <string>
#include <vector>

#include "client_options.hpp"
#include "http_client.hpp"
#include "text_table.hpp"

namespace calbench::cli {

using tables::text_of;
using tables::text_table;

// A request the daemon refused: its message printed, the command ends with exit_code.
struct RecordsRefused {
  int exit_code;
};

// The body as JSON ({"error": body} when it is not JSON).
nlohmann::json records_body(const HttpResponse& r);
// Prints "calbench WHAT: MESSAGE" for an answer that is not 2xx and throws RecordsRefused: exit 2
// for 400 and 404 (bad input, an unknown DUT, asset, certificate or run), else 1 (409: a
// duplicate or a run that cannot be certified; 503: no record store).
void require_success(const std::string& what, const HttpResponse& r);
// Runs `command`, turning connection and token problems into messages and exit codes.
int run_records_command(const std::string& what, const std::function<int()>& command);

// A path segment with every byte but A-Z a-z 0-9 - . _ ~ percent-escaped.
std::string path_escaped(const std::string& segment);

}  // namespace calbench::cli
