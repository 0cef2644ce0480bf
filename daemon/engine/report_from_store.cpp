#include "report_from_store.hpp"

#include <sstream>

#include "calbench/base/files.hpp"
#include "calbench/records/run_info.hpp"
#include "calbench/store/record_store.hpp"
#include "run_files.hpp"

namespace calbench::daemon {

namespace {

std::string joined(std::initializer_list<std::string> parts) {
  std::string out;
  for (const std::string& p : parts)
    if (!p.empty()) out += (out.empty() ? "" : " ") + p;
  return out;
}

}  // namespace

std::optional<CertificateBlock> certificate_block_from_store(const store::RecordStore& store,
                                                             std::string_view bench_id,
                                                             std::string_view run_id,
                                                             const nlohmann::json& run) {
  const std::vector<store::Certificate> revisions = store.certificates_of(bench_id, run_id);
  if (revisions.empty()) return std::nullopt;
  const store::Certificate& latest = revisions.back();  // oldest first
  CertificateBlock b;
  b.number = latest.number;
  b.revision = latest.revision;
  b.reissue_reason = latest.reason;
  b.issued_date = latest.issued_utc.substr(0, latest.issued_utc.find('T'));
  b.signatory = latest.signatory;
  b.dut_serial = latest.dut_serial;
  if (!latest.dut_serial.empty())
    if (const std::optional<store::Dut> dut = store.dut(latest.dut_serial)) {
      b.dut_manufacturer = dut->manufacturer;
      b.dut_model = dut->model;
      b.customer = dut->customer.empty() ? dut->owner : dut->customer;
      b.dut_description = dut->notes;
    }
  b.equipment = equipment_of_run_json(run);
  for (CertificateEquipment& e : b.equipment) {
    if (e.asset_number.empty()) continue;
    if (const std::optional<store::Asset> asset = store.asset(e.asset_number))
      e.description = joined(
          {asset->manufacturer, asset->model, asset->serial.empty() ? "" : "s/n " + asset->serial});
  }
  return b;
}

std::optional<std::string> certificate_report_html(const store::RecordStore* store,
                                                   std::string_view bench_id,
                                                   const std::filesystem::path& dir) {
  if (!store) return std::nullopt;
  try {
    const records::RunInfo info = records::read_run_info(dir / "run.json");
    const nlohmann::json run = records::to_json(info);
    const std::optional<CertificateBlock> block = certificate_block_from_store(
        *store, bench_id, info.id.empty() ? dir.filename().string() : info.id, run);
    if (!block) return std::nullopt;
    const std::optional<std::string> calibration = base::read_file(dir / "calibration.json");
    const std::filesystem::path journal = dir / "journal.jsonl";
    JournalDerived derived = derive_from_journal(
        journal,
        DeriveOptions{.readings_csv = false, .calibration_rows = false, .calibration = false});
    const TextSource csv = readings_csv_source(journal, derived);
    const ReportData data = report_data(std::move(derived));
    std::ostringstream page;
    write_report_html(page, run, csv, calibration ? &*calibration : nullptr, data, &*block);
    return std::move(page).str();
  } catch (const std::exception&) {
    return std::nullopt;
  }
}

}  // namespace calbench::daemon
