// The certificate of a run from the lab's record store: when the store holds an issued
// certificate for the run, report.html is rendered as that certificate (its number, revision,
// date of issue and signatory, the DUT as the store registers it, the reference equipment as
// run.json recorded it with each asset's description); otherwise the run's draft stands.
#pragma once

#include <filesystem>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>
#include <string_view>

#include "report_parts.hpp"

namespace calbench::store {
class RecordStore;
}

namespace calbench::daemon {

// The block of the run's latest certificate revision; nullopt when the store holds none for
// (bench_id, run_id). `run` is the run's run.json. Throws store::StoreError as the store does.
std::optional<CertificateBlock> certificate_block_from_store(const store::RecordStore& store,
                                                             std::string_view bench_id,
                                                             std::string_view run_id,
                                                             const nlohmann::json& run);

// report.html of the finished run in `dir` as its certificate, from its files (run.json,
// calibration.json as written, the journal's readings): nullopt without a store (null), without
// a certificate for the run, or when the store cannot be reached or the files read (the draft,
// report.html, stands then).
std::optional<std::string> certificate_report_html(const store::RecordStore* store,
                                                   std::string_view bench_id,
                                                   const std::filesystem::path& dir);

}  // namespace calbench::daemon
