// Manager::check_records: before a run is created, its reference equipment and its DUT against
// the record store (docs/operations.md "The record store"). A refusal names what is wrong and
// where: the bench config's asset by its pointer, the sequence's DUT by /metadata/dut/serial.
#include <algorithm>
#include <chrono>
#include <ctime>

#include "budget_inputs.hpp"
#include "calbench/jsonio/parse.hpp"
#include "calbench/store/record_store.hpp"
#include "manager_detail.hpp"
#include "run/store_sink.hpp"

namespace calbench::daemon {

using nlohmann::json;

namespace {

// Today's calendar date, UTC, as the store's dates are written (YYYY-MM-DD).
std::string today_utc() {
  const std::time_t t = std::time(nullptr);
  char text[16];
  std::strftime(text, sizeof text, "%Y-%m-%d", std::gmtime(&t));
  return text;
}

struct BenchAsset {
  std::string instrument, asset_number, pointer;  // pointer: of the asset in the bench config
};

// Every instrument of the bench tied to an asset, with the JSON Pointer of its `asset` in the
// bench config as written (the parsed config puts the sweep stage first).
std::vector<BenchAsset> bench_assets(const instruments::BenchConfig& bench,
                                     const std::string& bench_text) {
  const json doc = jsonio::parse_or_discarded(bench_text);
  const auto pointer_of = [&](const char* list, const std::string& name) {
    if (doc.is_object() && doc.contains(list) && doc[list].is_array())
      for (std::size_t i = 0; i < doc[list].size(); ++i)
        if (doc[list][i].is_object() && doc[list][i].value("name", "") == name)
          return "/" + std::string(list) + "/" + std::to_string(i) + "/asset";
    return "/" + std::string(list) + "/" + name + "/asset";
  };
  std::vector<BenchAsset> out;
  for (const auto& s : bench.stages)
    if (!s.asset.empty()) out.push_back({s.name, s.asset, pointer_of("stages", s.name)});
  for (const auto& m : bench.meters)
    if (!m.asset.empty()) out.push_back({m.name, m.asset, pointer_of("meters", m.name)});
  return out;
}

// The asset's own certificate into run.json's equipment entry (new keys: its number, issue date
// and stated uncertainty), so that the run's budget needs no store; a stated uncertainty the
// budget cannot read is a reason to refuse the run.
std::optional<std::string> record_certificate(const store::Asset& asset, json& entry) {
  if (asset.certificate_number.empty()) return std::nullopt;
  entry["certificate_number"] = asset.certificate_number;
  entry["certificate_issued_date"] = asset.issued_date;
  if (asset.stated_uncertainty.is_null()) return std::nullopt;
  try {
    stated_dc_voltage(asset.stated_uncertainty, "asset \"" + asset.asset_number + "\"");
  } catch (const std::invalid_argument& e) {
    return std::string(e.what()) + " (correct it: calbench asset add " + asset.asset_number +
           " --replace)";
  }
  entry["stated_uncertainty"] = asset.stated_uncertainty;
  return std::nullopt;
}

// Each meter's `budget_uses_certificate`: whether its certificate's U and k replace the data
// sheet in the run's budget (meter_certificate_of).
void mark_budget_certificates(json& equipment, const instruments::BenchConfig& bench) {
  std::vector<std::string> meters;
  for (const auto& m : bench.meters) meters.push_back(m.name);
  const std::vector<std::string> used = instruments_using_certificate(equipment, meters);
  for (const std::string& name : meters)
    if (equipment["instruments"].contains(name))
      equipment["instruments"][name]["budget_uses_certificate"] =
          std::find(used.begin(), used.end(), name) != used.end();
}

ApiResult unreachable(const RunStoreWriter& writer, const std::string& what) {
  return {503,
          {{"error", "the record store " + writer.shown() + " cannot be reached to check " + what +
                         "; send the run again once it answers"}}};
}

}  // namespace

std::optional<ApiResult> Manager::check_records(const sequences::Sequence& sequence,
                                                bool request_override,
                                                records::RunInfo& info) const {
  const std::vector<BenchAsset> assets = bench_assets(bench_, options_.bench_text);
  const std::optional<sequences::DutReference>& dut = sequence.metadata.dut;
  if (assets.empty() && !dut) return std::nullopt;
  const bool override_given = request_override || sequence.metadata.equipment_override;
  const std::string what = assets.empty() ? "the DUT" : dut ? "the DUT and the equipment"
                                                            : "the equipment";
  const std::shared_ptr<store::RecordStore> s = record_store();
  if (!s) return unreachable(*store_writer_, what);
  const std::string source = bench_.source.empty() ? "bench config" : bench_.source;
  try {
    json problems = json::array();
    json checked = json::object();
    bool used_override = false;
    const std::string today = today_utc();
    for (const BenchAsset& a : assets) {
      const std::optional<store::Asset> asset = s->asset(a.asset_number);
      if (!asset) {
        problems.push_back(
            {{"source", source},
             {"pointer", a.pointer},
             {"reason", "the asset \"" + a.asset_number + "\" of " + a.instrument +
                            " is not in the record store " + s->location() +
                            " (add it: calbench asset add)"}});
        continue;
      }
      const bool past_due = !asset->due_date.empty() && asset->due_date < today;
      checked[a.instrument] = {
          {"asset", a.asset_number}, {"due_date", asset->due_date}, {"past_due", past_due}};
      if (const auto bad = record_certificate(*asset, checked[a.instrument])) {
        problems.push_back({{"source", source}, {"pointer", a.pointer}, {"reason", *bad}});
        continue;
      }
      if (!past_due) continue;
      if (override_given) {
        used_override = true;
        continue;
      }
      problems.push_back(
          {{"source", source},
           {"pointer", a.pointer},
           {"reason", "the asset \"" + a.asset_number + "\" of " + a.instrument +
                          " was due for calibration on " + asset->due_date +
                          (asset->certificate_number.empty()
                               ? std::string()
                               : " (certificate " + asset->certificate_number + ")") +
                          ": send \"equipment_override\": true (in the request, or in the "
                          "sequence's metadata) to run with it anyway"}});
    }
    if (!problems.empty())
      return ApiResult{400,
                       {{"error", "the bench's reference equipment cannot be used"},
                        {"errors", problems}}};
    if (dut && !s->dut(dut->serial)) {
      if (!dut->register_unknown)
        return ApiResult{
            400,
            {{"error", "unknown DUT"},
             {"errors",
              json::array({{{"source", "request body"},
                            {"pointer", "/metadata/dut/serial"},
                            {"reason", "the DUT \"" + dut->serial +
                                           "\" is not in the record store " + s->location() +
                                           ": add it (calbench dut add), or give "
                                           "metadata.dut.register to add it with this run"}}})}}};
      store::Dut added;
      added.serial = dut->serial;
      added.manufacturer = dut->manufacturer;
      added.model = dut->model;
      added.owner = dut->owner;
      added.customer = dut->customer;
      added.notes = dut->notes;
      try {
        s->add_dut(added);
      } catch (const store::StoreError& e) {
        // Another submission registered it a moment ago: it is known now.
        if (e.kind() != store::StoreError::Kind::duplicate) throw;
      }
    }
    if (!assets.empty()) {
      info.equipment = json{{"checked_on", today},
                            {"override", used_override},
                            {"instruments", std::move(checked)}};
      mark_budget_certificates(*info.equipment, bench_);
    }
  } catch (const store::StoreError& e) {
    if (e.kind() == store::StoreError::Kind::unreachable) return unreachable(*store_writer_, what);
    return ApiResult{500, {{"error", "the record store " + s->location() + ": " + e.what()}}};
  }
  return std::nullopt;
}

}  // namespace calbench::daemon
