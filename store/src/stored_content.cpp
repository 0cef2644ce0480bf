#include "stored_content.hpp"

#include <charconv>
#include <cmath>
#include <cstdio>

namespace calbench::store {

namespace {

using Kind = StoreError::Kind;

[[noreturn]] void invalid(const std::string& what) { throw StoreError(Kind::invalid, what); }

bool has_control_character(std::string_view text) {
  for (const char c : text) {
    if (static_cast<unsigned char>(c) < 0x20 || c == 0x7f) return true;
  }
  return false;
}

// A key (a serial, an asset number, a bench or run id): not empty, no surrounding blanks, no
// control characters.
void check_key(std::string_view value, const std::string& what) {
  if (value.empty()) invalid(what + " is empty");
  if (value.front() == ' ' || value.back() == ' ') {
    invalid(what + " '" + std::string(value) + "' begins or ends with a blank");
  }
  if (has_control_character(value)) invalid(what + " holds a control character");
}

bool is_calendar_date(std::string_view date) {
  if (date.size() != 10 || date[4] != '-' || date[7] != '-') return false;
  for (const std::size_t i : {0u, 1u, 2u, 3u, 5u, 6u, 8u, 9u}) {
    if (date[i] < '0' || date[i] > '9') return false;
  }
  const int month = (date[5] - '0') * 10 + (date[6] - '0');
  const int day = (date[8] - '0') * 10 + (date[9] - '0');
  return month >= 1 && month <= 12 && day >= 1 && day <= 31;
}

void check_date(std::string_view date, const std::string& what) {
  if (!date.empty() && !is_calendar_date(date)) {
    invalid(what + " '" + std::string(date) + "' is not a date YYYY-MM-DD");
  }
}

void check_number(const std::optional<double>& number, const std::string& what) {
  if (number && !std::isfinite(*number)) invalid(what + " is not a finite number");
}

nlohmann::json optional_json(const std::optional<double>& number) {
  return number ? nlohmann::json(*number) : nlohmann::json(nullptr);
}

}  // namespace

void check_run(const StoredRun& run) {
  check_key(run.bench_id, "the run's bench_id");
  check_key(run.run_id, "the run_id of a run of bench '" + run.bench_id + "'");
  const std::string of_run = "run '" + run.run_id + "' of bench '" + run.bench_id + "'";
  if (!run.dut_serial.empty()) check_key(run.dut_serial, "the DUT serial of " + of_run);
  if (run.state.empty()) invalid("the state of " + of_run + " is empty");
  for (std::size_t i = 0; i < run.equipment.size(); ++i) {
    const RunEquipment& item = run.equipment[i];
    const std::string what = "equipment[" + std::to_string(i) + "] of " + of_run;
    if (item.instrument.empty()) invalid("the instrument of " + what + " is empty");
    check_date(item.due_date, "the due_date of " + what);
  }
  for (std::size_t i = 0; i < run.values.size(); ++i) {
    const CalibratedValue& value = run.values[i];
    const std::string what = "values[" + std::to_string(i) + "] (" + value.model + " " +
                             value.axis + " " + value.quantity + ") of " + of_run;
    if (value.model.empty()) invalid("the model of " + what + " is empty");
    if (value.quantity.empty()) invalid("the quantity of " + what + " is empty");
    if (has_control_character(value.model) || has_control_character(value.axis) ||
        has_control_character(value.quantity)) {
      invalid("the model, axis or quantity of " + what + " holds a control character");
    }
    check_number(value.value, "the value of " + what);
    check_number(value.u, "u of " + what);
    check_number(value.expanded_u, "U of " + what);
    check_number(value.k, "k of " + what);
  }
  if (!run.conditions.is_null() && !run.conditions.is_object()) {
    invalid("the conditions of " + of_run + " are not a JSON object");
  }
}

void check_dut(const Dut& dut) { check_key(dut.serial, "the DUT's serial"); }

void check_asset(const Asset& asset) {
  check_key(asset.asset_number, "the asset number");
  const std::string of_asset = "asset '" + asset.asset_number + "'";
  if (asset.kind != "meter" && asset.kind != "stage" && asset.kind != "environment") {
    invalid("the kind of " + of_asset + " is '" + asset.kind +
            "': it is one of meter, stage, environment");
  }
  check_date(asset.issued_date, "the issued_date of " + of_asset);
  check_date(asset.due_date, "the due_date of " + of_asset);
  if (!asset.issued_date.empty() && !asset.due_date.empty() && asset.due_date < asset.issued_date) {
    invalid("the due_date " + asset.due_date + " of " + of_asset + " is before its issued_date " +
            asset.issued_date);
  }
  if (!asset.stated_uncertainty.is_null() && !asset.stated_uncertainty.is_object()) {
    invalid("the stated_uncertainty of " + of_asset + " is neither null nor a JSON object");
  }
}

void check_signatory(std::string_view signatory) {
  if (signatory.find_first_not_of(' ') == std::string_view::npos) {
    invalid("a certificate needs a signatory (who authorises it)");
  }
  if (has_control_character(signatory)) invalid("the signatory holds a control character");
}

std::string content_of(const StoredRun& run) {
  nlohmann::json equipment = nlohmann::json::array();
  for (const RunEquipment& item : run.equipment) {
    equipment.push_back({{"instrument", item.instrument},
                         {"asset_number", item.asset_number},
                         {"identity", item.identity},
                         {"due_date", item.due_date},
                         {"past_due", item.past_due}});
  }
  nlohmann::json values = nlohmann::json::array();
  for (const CalibratedValue& value : run.values) {
    values.push_back({{"model", value.model},
                      {"axis", value.axis},
                      {"quantity", value.quantity},
                      {"value", value.value},
                      {"u", optional_json(value.u)},
                      {"U", optional_json(value.expanded_u)},
                      {"k", optional_json(value.k)}});
  }
  const nlohmann::json content = {{"bench_id", run.bench_id},
                                  {"run_id", run.run_id},
                                  {"dut_serial", run.dut_serial},
                                  {"state", run.state},
                                  {"sequence_name", run.sequence_name},
                                  {"started_utc", run.started_utc},
                                  {"ended_utc", run.ended_utc},
                                  {"equipment", equipment},
                                  {"equipment_override", run.equipment_override},
                                  {"values", values},
                                  {"conditions", run.conditions},
                                  {"calibration_sha256", run.calibration_sha256}};
  return content.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace);
}

namespace {

void append_number(std::string& line, double number) {
  char buffer[32];
  line.append(buffer, std::to_chars(buffer, buffer + sizeof buffer, number).ptr);
}

void append_optional(std::string& line, const std::optional<double>& number) {
  line += '\t';
  if (number) append_number(line, *number);
}

std::optional<double> number_in(std::string_view field, bool optional, const std::string& what) {
  if (field.empty() && optional) return std::nullopt;
  double number = 0;
  const auto [end, error] = std::from_chars(field.data(), field.data() + field.size(), number);
  if (error != std::errc{} || end != field.data() + field.size()) {
    throw StoreError(Kind::schema, what + " holds '" + std::string(field) +
                                       "' in its value_lines where a number belongs");
  }
  return number;
}

}  // namespace

std::string value_lines_of(const std::vector<CalibratedValue>& values) {
  std::string lines;
  lines.reserve(values.size() * 64);
  for (const CalibratedValue& value : values) {
    lines += value.model;
    lines += '\t';
    lines += value.axis;
    lines += '\t';
    lines += value.quantity;
    lines += '\t';
    append_number(lines, value.value);
    append_optional(lines, value.u);
    append_optional(lines, value.expanded_u);
    append_optional(lines, value.k);
    lines += '\n';
  }
  return lines;
}

std::vector<CalibratedValue> values_of_lines(std::string_view lines, const std::string& what) {
  std::vector<CalibratedValue> values;
  while (!lines.empty()) {
    const std::size_t end = lines.find('\n');
    std::string_view line = lines.substr(0, end);
    lines = end == std::string_view::npos ? std::string_view() : lines.substr(end + 1);
    std::string_view fields[7];
    std::size_t count = 0;
    for (; count < 7; ++count) {
      const std::size_t tab = line.find('\t');
      fields[count] = line.substr(0, tab);
      if (tab == std::string_view::npos) {
        line = {};
        ++count;
        break;
      }
      line = line.substr(tab + 1);
    }
    if (count != 7 || !line.empty()) {
      throw StoreError(Kind::schema, what + " has a line of value_lines without 7 fields");
    }
    values.push_back(
        CalibratedValue{std::string(fields[0]), std::string(fields[1]), std::string(fields[2]),
                        *number_in(fields[3], false, what), number_in(fields[4], true, what),
                        number_in(fields[5], true, what), number_in(fields[6], true, what)});
  }
  return values;
}

std::string certificate_number(std::string_view year, std::int64_t count) {
  char digits[32];
  std::snprintf(digits, sizeof digits, "%06lld", static_cast<long long>(count));
  return "CB-" + std::string(year) + "-" + digits;
}

}  // namespace calbench::store
