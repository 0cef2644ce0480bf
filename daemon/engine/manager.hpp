// The daemon's core: the bench, the runs in the data directory, at most one campaign at a time.
// The HTTP API is a thin layer over this class.
#pragma once

#include <filesystem>
#include <memory>
#include <mutex>
#include <nlohmann/json.hpp>
#include <optional>
#include <string>

#include "calbench/instruments/bench_config.hpp"

namespace calbench::daemon {

class BenchIo;
class Campaign;
class EventBus;

struct ApiResult {
  int status = 200;
  nlohmann::json body;
};

struct ManagerOptions {
  std::filesystem::path data_dir;
  std::string software_version;
  std::string bench_text;  // the bench config as given, for run.json
};

class Manager {
 public:
  Manager(instruments::BenchConfig bench, ManagerOptions options, std::unique_ptr<BenchIo> io,
          EventBus& events);
  ~Manager();

  ApiResult submit(const std::string& sequence_text);  // 201 {id}, 400 {errors}, 409 busy
  ApiResult list_runs() const;
  ApiResult run_status(const std::string& id) const;
  ApiResult control(const std::string& id, const std::string& action);  // pause|resume|abort|ack
  ApiResult calibration(const std::string& id) const;
  // Contents of a run's file (readings.csv, report.html); nullopt when there is none.
  std::optional<std::string> run_file(const std::string& id, const std::string& name) const;
  ApiResult bench_status() const;

  void shut_down();  // SIGTERM: the campaign finishes its position, parks, stays resumable
  void wait_idle();  // until no campaign runs
  bool valid_run_id(const std::string& id) const;

 private:
  std::filesystem::path run_dir(const std::string& id) const;
  nlohmann::json status_json(const std::string& id) const;
  ApiResult start_campaign(const std::string& id, bool resume);
  void reap_finished();

  instruments::BenchConfig bench_;
  ManagerOptions options_;
  std::unique_ptr<BenchIo> io_;
  EventBus& events_;
  mutable std::mutex mutex_;
  std::unique_ptr<Campaign> campaign_;
  std::string campaign_id_;
};

}  // namespace calbench::daemon
