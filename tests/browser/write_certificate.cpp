// The browser test's helper: a run directory's report.html made again with a certificate block
// (what a lab issues; the record store's `calbench certificate issue` fills the same block).
// Usage: write_certificate RUN_DIR CERTIFICATE_JSON OUT_HTML. Exit 0, or 1 with the error.
#include <fstream>
#include <iostream>
#include <sstream>

#include "calbench/jsonio/parse.hpp"
#include "engine/report_parts.hpp"
#include "engine/run_files.hpp"

namespace {

std::string slurp(const std::filesystem::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream text;
  text << in.rdbuf();
  if (!in) throw std::runtime_error(p.string() + ": cannot read the file");
  return std::move(text).str();
}

}  // namespace

int main(int argc, char** argv) {
  using namespace calbench;
  if (argc != 4) {
    std::cerr << "usage: write_certificate RUN_DIR CERTIFICATE_JSON OUT_HTML\n";
    return 1;
  }
  try {
    const std::filesystem::path dir = argv[1];
    const nlohmann::json run = jsonio::parse(slurp(dir / "run.json"));
    const std::string calibration = slurp(dir / "calibration.json");
    const daemon::CertificateBlock block =
        daemon::certificate_block_from_json(jsonio::parse(slurp(argv[2])), argv[2]);
    const std::filesystem::path journal = dir / "journal.jsonl";
    daemon::JournalDerived derived = daemon::derive_from_journal(
        journal, daemon::DeriveOptions{
                     .readings_csv = false, .calibration_rows = false, .calibration = false});
    const daemon::TextSource csv = daemon::readings_csv_source(journal, derived);
    const daemon::ReportData data = daemon::report_data(std::move(derived));
    std::ofstream out(argv[3], std::ios::binary);
    daemon::write_report_html(out, run, csv, &calibration, data, &block);
    out.flush();
    if (!out) throw std::runtime_error(std::string(argv[3]) + ": cannot write the file");
  } catch (const std::exception& e) {
    std::cerr << "write_certificate: " << e.what() << "\n";
    return 1;
  }
  return 0;
}
