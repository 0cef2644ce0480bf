// Issue 23 item 5: the meters' own calibration certificates over their data sheets. The stated
// U and k of the assets' certificates (as run.json's `equipment` records them at submission)
// replace the data sheet's gain and offset rows in every model's budget, normal with u = U / k,
// where every meter has a certificate that may be used (not past due); otherwise the data sheet
// stays, and the report labels it the data-sheet fallback. The report cites each certificate
// (number, U, k, due), and the certificate block is filled from the record store when the run
// has an issued certificate.
#include <gtest/gtest.h>
#include <unistd.h>

#include <cmath>
#include <filesystem>

#include "calbench/base/files.hpp"
#include "calbench/store/record_store.hpp"
#include "engine/budget_inputs.hpp"
#include "engine/report_from_store.hpp"
#include "engine/report_parts.hpp"
#include "engine/run_files.hpp"

namespace calbench::daemon {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

const std::string source_dir = CALBENCH_SOURCE_DIR;

std::string slurp(const std::string& path) { return base::read_file(path).value_or(""); }

json stated(double reading_fraction, double range_fraction, double k, double range_v = 10) {
  return {{"source", "Volt Lab"},
          {"terms",
           {{"dc_voltage", json::array({{{"range_v", range_v},
                                         {"reading_fraction", reading_fraction},
                                         {"range_fraction", range_fraction},
                                         {"k", k}}})}}}};
}

json entry(const std::string& asset, const std::string& number, const json& stated_u,
           bool past_due = false) {
  return {{"asset", asset},
          {"due_date", past_due ? "2020-01-01" : "2099-01-01"},
          {"past_due", past_due},
          {"certificate_number", number},
          {"certificate_issued_date", "2026-01-01"},
          {"stated_uncertainty", stated_u}};
}

// Three meters with certificates; dmm-z's has the largest U.
json equipment_of_three(bool z_past_due = false) {
  return {{"checked_on", "2026-12-24"},
          {"override", z_past_due},
          {"instruments",
           {{"dmm-x", entry("A-X", "VL-1", stated(1.0e-5, 1e-6, 2))},
            {"dmm-y", entry("A-Y", "VL-2", stated(1.0e-5, 1e-6, 2))},
            {"dmm-z", entry("A-Z", "VL-3", stated(3.0e-5, 2e-6, 2.2), z_past_due)}}}};
}

json run_with(const json& equipment) {
  json run{{"id", "cert-run"},
           {"state", "completed"},
           {"started", "2026-12-24T10:00:00Z"},
           {"ended", "2026-12-24T11:00:00Z"},
           {"bench", json::parse(slurp(source_dir + "/config/sim-bench.json"))},
           {"sequence", {{"name", "paper-3axis"}, {"meter", {{"range_v", 10}}}}},
           {"instruments", {{"dmm-x", "HEWLETT-PACKARD,34401A,0,11-5-2"}}}};
  if (!equipment.is_null()) run["equipment"] = equipment;
  return run;
}

const json* contribution(const json& budget, const std::string& starts_with) {
  for (const json& c : budget.at("contributions"))
    if (c.at("source").get<std::string>().rfind(starts_with, 0) == 0) return &c;
  return nullptr;
}

std::string refusal(const json& stated_u) {
  try {
    stated_dc_voltage(stated_u, "asset \"A-1\"");
  } catch (const std::invalid_argument& e) {
    return e.what();
  }
  return "accepted";
}

TEST(EquipmentCertificates, TheStatedUncertaintyIsReadAndABadOneRefusedWithItsPointer) {
  const auto ranges = stated_dc_voltage(stated(1.2e-5, 2e-6, 2), "asset");
  ASSERT_EQ(ranges.size(), 1u);
  EXPECT_DOUBLE_EQ(ranges[0].range_v, 10);
  EXPECT_DOUBLE_EQ(ranges[0].expanded.reading_fraction, 1.2e-5);
  EXPECT_DOUBLE_EQ(ranges[0].expanded.range_fraction, 2e-6);
  EXPECT_DOUBLE_EQ(ranges[0].coverage_factor, 2);
  EXPECT_TRUE(stated_dc_voltage(nullptr, "asset").empty());
  EXPECT_TRUE(stated_dc_voltage({{"source", "x"}, {"terms", json::object()}}, "asset").empty());

  json bad = stated(1.2e-5, 2e-6, 0);
  EXPECT_EQ(refusal(bad),
            "asset \"A-1\": /stated_uncertainty/terms/dc_voltage/0/k is not a coverage factor "
            "above 0");
  bad = stated(1.2e-5, 2e-6, 2, 5);
  EXPECT_NE(refusal(bad).find("/terms/dc_voltage/0/range_v is not a range of the 34401A"),
            std::string::npos);
  bad = stated(-1e-5, 2e-6, 2);
  EXPECT_NE(refusal(bad).find("/terms/dc_voltage/0/reading_fraction is not a fraction >= 0"),
            std::string::npos);
  bad = stated(1e-5, 2e-6, 2);
  bad["terms"]["dc_voltage"].push_back(bad["terms"]["dc_voltage"][0]);
  EXPECT_NE(refusal(bad).find("/terms/dc_voltage/1/range_v gives a range a second time"),
            std::string::npos);
  bad["terms"]["dc_voltage"] = json::array({{{"range_v", 10}, {"k", 2}}});
  EXPECT_NE(refusal(bad).find("/terms/dc_voltage/0/reading_fraction is missing"),
            std::string::npos);
  EXPECT_NE(refusal(json::array()).find("/stated_uncertainty is not an object"), std::string::npos);
}

TEST(EquipmentCertificates, EveryMeterNeedsAUsableCertificateAndTheLargestUIsUsed) {
  const std::vector<std::string> meters{"dmm-x", "dmm-y", "dmm-z"};
  const auto m = meter_certificate_of(equipment_of_three(), meters);
  ASSERT_TRUE(m);
  ASSERT_EQ(m->ranges.size(), 1u);
  EXPECT_DOUBLE_EQ(m->ranges[0].expanded.reading_fraction, 3.0e-5);
  EXPECT_DOUBLE_EQ(m->ranges[0].coverage_factor, 2.2);
  EXPECT_NE(m->source.find("VL-1 (asset A-X, dmm-x)"), std::string::npos) << m->source;
  EXPECT_NE(m->source.find("VL-3"), std::string::npos) << m->source;
  EXPECT_EQ(m->on(1.0), nullptr);  // a range no certificate states: the data sheet
  EXPECT_EQ(instruments_using_certificate(equipment_of_three(), meters), meters);

  // A meter past due (run by override): its certificate no longer vouches for it.
  EXPECT_FALSE(meter_certificate_of(equipment_of_three(true), meters));
  // A meter without a certificate, or without a stated uncertainty: the data sheet for all.
  json missing = equipment_of_three();
  missing["instruments"].erase("dmm-y");
  EXPECT_FALSE(meter_certificate_of(missing, meters));
  json unstated = equipment_of_three();
  unstated["instruments"]["dmm-y"].erase("stated_uncertainty");
  EXPECT_FALSE(meter_certificate_of(unstated, meters));
  EXPECT_TRUE(instruments_using_certificate(unstated, meters).empty());
  // Certificates stating different ranges: only the ranges all of them state.
  json ranges = equipment_of_three();
  ranges["instruments"]["dmm-x"]["stated_uncertainty"]["terms"]["dc_voltage"].push_back(
      {{"range_v", 1}, {"reading_fraction", 1e-5}, {"range_fraction", 1e-6}, {"k", 2}});
  const auto ten_only = meter_certificate_of(ranges, meters);
  ASSERT_TRUE(ten_only);
  EXPECT_EQ(ten_only->ranges.size(), 1u);
  EXPECT_FALSE(meter_certificate_of(nullptr, meters));
}

TEST(EquipmentCertificates, TheCertificatesUAndKReplaceTheDataSheetsGainAndOffsetInEveryBudget) {
  const std::string csv = slurp(source_dir + "/calibration/data/paper-example.csv");
  calibration::CalibrationOptions with =
      calibration_options_for_run(run_with(equipment_of_three()));
  ASSERT_TRUE(with.type_b.meter_certificate);
  calibration::CalibrationOptions without = calibration_options_for_run(run_with(nullptr));
  EXPECT_FALSE(without.type_b.meter_certificate);
  with.monte_carlo.trials = without.monte_carlo.trials = 0;
  const auto cert = calibrate_readings_csv(csv, with);
  const auto sheet = calibrate_readings_csv(csv, without);
  ASSERT_TRUE(cert && sheet);

  const double u_gain = 3.0e-5 / 2.2, u_offset = 2e-6 * 10 / 2.2;
  const json& bias = (*cert)["axes"]["X"]["tumble"]["uncertainty_budget"]["bias_v"];
  const json* gain = contribution(bias, "meter gain");
  const json* offset = contribution(bias, "meter offset");
  ASSERT_TRUE(gain && offset) << bias.dump(1);
  EXPECT_EQ((*gain)["distribution"], "normal");
  EXPECT_NEAR((*gain)["value"].get<double>(), u_gain, 1e-15);
  EXPECT_NEAR((*offset)["value"].get<double>(), u_offset, 1e-15);
  const std::string source = (*gain)["source"];
  EXPECT_NE(source.find("certificates VL-1"), std::string::npos) << source;
  EXPECT_NE(source.find("U = 0.003 % of reading + 0.0002 % of range, k = 2.2"), std::string::npos)
      << source;
  // The rows the certificate does not state stay the data sheet's.
  EXPECT_TRUE(contribution(bias, "meter linearity: "));
  const json& sheet_bias = (*sheet)["axes"]["X"]["tumble"]["uncertainty_budget"]["bias_v"];
  EXPECT_EQ((*contribution(sheet_bias, "meter gain"))["distribution"], "rectangular");
  EXPECT_NE(bias.at("combined"), sheet_bias.at("combined"));

  // Every other model's budget: each meter and range's gain and offset rows from the certificate.
  std::size_t model_rows = 0;
  for (const auto& [key, value] : cert->items()) {
    if (!value.is_object() || !value.contains("uncertainty_budget")) continue;
    for (const auto& [quantity, b] : value["uncertainty_budget"].items()) {
      if (!b.is_object() || !b.contains("contributions")) continue;
      for (const json& c : b["contributions"]) {
        const std::string s = c["source"];
        if (s.rfind("meter gain", 0) != 0 && s.rfind("meter offset", 0) != 0) continue;
        ++model_rows;
        EXPECT_EQ(c["distribution"], "normal") << key << " " << quantity << " " << s;
        EXPECT_NE(s.find("certificates VL-1"), std::string::npos) << s;
      }
    }
  }
  EXPECT_GT(model_rows, 0u) << "no model budget outside the axes";
}

TEST(EquipmentCertificates, TheMonteCarloDrawsTheCertificatesTermsAsNormal) {
  const std::string csv = slurp(source_dir + "/calibration/data/paper-example.csv");
  json equipment = equipment_of_three();
  // A meter term large enough to dominate the bias: the draws' shape shows in the interval.
  for (const char* m : {"dmm-x", "dmm-y", "dmm-z"})
    equipment["instruments"][m]["stated_uncertainty"] = stated(2e-4, 4e-4, 2);
  calibration::CalibrationOptions options = calibration_options_for_run(run_with(equipment));
  options.monte_carlo.trials = 20000;
  const auto cal = calibrate_readings_csv(csv, options);
  ASSERT_TRUE(cal);
  const json& bias = (*cal)["axes"]["X"]["tumble"]["uncertainty_budget"]["bias_v"];
  ASSERT_TRUE(bias.contains("monte_carlo")) << bias.dump(1);
  const double u = bias.at("combined");
  const json& mc = bias["monte_carlo"];
  EXPECT_NEAR(mc.at("u").get<double>(), u, 0.03 * u);
  // Normal: the 95 % half-width is 1.96 u (a rectangular draw of the same u gives 1.65 u).
  const double half_width = 0.5 * (mc.at("high_95").get<double>() - mc.at("low_95").get<double>());
  EXPECT_NEAR(half_width / u, 1.96, 0.06) << mc.dump();
}

TEST(EquipmentCertificates, TheReportCitesEachCertificateAndLabelsTheDataSheetFallback) {
  const json run = run_with(equipment_of_three());
  const std::string page = report_html(run, "", std::nullopt, {});
  EXPECT_NE(page.find("DRAFT, not a certificate"), std::string::npos);
  for (const char* text : {"VL-1", "VL-2", "VL-3", "2099-01-01",
                           "the certificate's stated U and k: U = 0.001 % of reading + 0.0001 "
                           "% of range, k = 2 (10 V range) (Volt Lab)"})
    EXPECT_NE(page.find(text), std::string::npos) << text;
  EXPECT_EQ(page.find("data-sheet fallback</b>: the manufacturer"), std::string::npos);
  EXPECT_NE(page.find("meter accuracy in the budget</th><td class='l'>the meters' calibration "
                      "certificates' stated U and k"),
            std::string::npos);

  // A meter without a stated uncertainty: no meter's certificate feeds the budget.
  json unstated = equipment_of_three();
  unstated["instruments"]["dmm-y"].erase("stated_uncertainty");
  const std::string fallback = report_html(run_with(unstated), "", std::nullopt, {});
  EXPECT_NE(fallback.find("VL-2"), std::string::npos);
  EXPECT_NE(fallback.find("<b>data-sheet fallback</b>"), std::string::npos);
  EXPECT_EQ(fallback.find("the certificate's stated U and k"), std::string::npos);
  EXPECT_EQ(fallback.find("meter accuracy in the budget"), std::string::npos);
}

TEST(EquipmentCertificates, TheCertificateBlockIsFilledFromTheStore) {
  const fs::path dir =
      fs::temp_directory_path() / ("calbench-cert-block-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const auto s = store::open_record_store((dir / "records.sqlite").string());
  s->add_dut({"SN-778", "Analog Devices", "ADXL335", "Owner Ltd", "Acme Sensors Ltd", "", ""});
  s->put_asset({"A-Z", "meter", "Agilent", "34401A", "MY41", "VL-3", "2026-01-01", "2099-01-01",
                stated(3.0e-5, 2e-6, 2.2), ""});
  json run = run_with(equipment_of_three());
  EXPECT_FALSE(certificate_block_from_store(*s, "bench-1", "cert-run", run));  // none issued

  store::StoredRun stored;
  stored.bench_id = "bench-1";
  stored.run_id = "cert-run";
  stored.dut_serial = "SN-778";
  stored.state = "completed";
  stored.started_utc = "2026-12-24T10:00:00Z";
  stored.ended_utc = "2026-12-24T11:00:00Z";
  s->record_run(stored);
  const store::Certificate issued = s->issue_certificate("bench-1", "cert-run", "Dr. A. Quality");
  auto block = certificate_block_from_store(*s, "bench-1", "cert-run", run);
  ASSERT_TRUE(block);
  EXPECT_EQ(block->number, issued.number);
  EXPECT_EQ(block->revision, 1);
  EXPECT_EQ(block->issued_date, issued.issued_utc.substr(0, 10));
  EXPECT_EQ(block->signatory, "Dr. A. Quality");
  EXPECT_EQ(block->dut_manufacturer, "Analog Devices");
  EXPECT_EQ(block->dut_model, "ADXL335");
  EXPECT_EQ(block->dut_serial, "SN-778");
  EXPECT_EQ(block->customer, "Acme Sensors Ltd");
  ASSERT_EQ(block->equipment.size(), 3u);
  const auto z =
      std::find_if(block->equipment.begin(), block->equipment.end(),
                   [](const CertificateEquipment& e) { return e.instrument == "dmm-z"; });
  ASSERT_NE(z, block->equipment.end());
  EXPECT_EQ(z->description, "Agilent 34401A s/n MY41");
  EXPECT_EQ(z->certificate_number, "VL-3");
  EXPECT_TRUE(z->budget_uses_certificate);

  // A re-issue: the block is the latest revision, with its reason.
  s->reissue_certificate(issued.number, "Dr. B. Second", "a typo in the customer's address");
  block = certificate_block_from_store(*s, "bench-1", "cert-run", run);
  ASSERT_TRUE(block);
  EXPECT_EQ(block->revision, 2);
  EXPECT_EQ(block->signatory, "Dr. B. Second");
  const std::string page = report_html(run, "", std::nullopt, {}, &*block);
  EXPECT_EQ(page.find("DRAFT, not a certificate"), std::string::npos);
  for (const std::string& text :
       {"Calibration certificate " + issued.number + ", revision 2",
        std::string("a typo in the customer"), std::string("Analog Devices"),
        std::string("Acme Sensors Ltd"), std::string("Agilent 34401A s/n MY41")})
    EXPECT_NE(page.find(text), std::string::npos) << text;
  fs::remove_all(dir);
}

}  // namespace
}  // namespace calbench::daemon
