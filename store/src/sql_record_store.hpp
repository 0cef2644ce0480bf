// The RecordStore over an sql::Connection: the store's logic, written once for both backends.
#pragma once

#include <memory>
#include <mutex>
#include <vector>

#include "calbench/store/record_store.hpp"
#include "sql_connection.hpp"

namespace calbench::store {

class SqlRecordStore final : public RecordStore {
 public:
  // Migrates the schema first (StoreError schema when the database is newer than this program).
  explicit SqlRecordStore(std::unique_ptr<sql::Connection> connection);

  std::string location() const override;

  bool record_run(const StoredRun& run) override;
  // Several runs in one transaction, each as record_run would record it: how many were new or
  // changed. For loading a store at once (the benchmark, a rebuild); all or none are written.
  std::size_t record_runs(const std::vector<StoredRun>& runs);
  std::optional<StoredRun> run(std::string_view bench_id, std::string_view run_id) const override;
  std::vector<std::string> run_ids(std::string_view bench_id) const override;
  std::vector<StoredRun> runs_of(std::string_view dut_serial) const override;
  std::vector<RunHeadlines> headlines_of(std::string_view dut_serial,
                                         const std::vector<ValueName>& wanted) const override;
  void forget_runs(std::string_view bench_id) override;

  Dut add_dut(const Dut& dut) override;
  std::optional<Dut> dut(std::string_view serial) const override;
  std::vector<Dut> duts() const override;

  void put_asset(const Asset& asset) override;
  std::optional<Asset> asset(std::string_view asset_number) const override;
  std::vector<Asset> assets() const override;

  Certificate issue_certificate(std::string_view bench_id, std::string_view run_id,
                                std::string_view signatory) override;
  Certificate reissue_certificate(std::string_view number, std::string_view signatory,
                                  std::string_view reason) override;
  std::vector<Certificate> certificate(std::string_view number) const override;
  std::vector<Certificate> certificates_of(std::string_view bench_id,
                                           std::string_view run_id) const override;

 private:
  bool record_run_in_transaction(const StoredRun& run, const std::string& content);
  std::vector<StoredRun> runs_where(std::string_view condition, const sql::Params& params) const;

  mutable std::mutex mutex_;  // one statement at a time on the one connection
  std::unique_ptr<sql::Connection> connection_;
};

}  // namespace calbench::store
