// calbench-sim as a library: every endpoint of a bench config served on one event loop.
#pragma once

#include <cstdint>
#include <filesystem>
#include <memory>
#include <optional>
#include <string>

namespace calbench::simulator {

struct SimulatorOptions {
  std::filesystem::path config_path;
  std::optional<double> time_scale;
  std::optional<std::uint64_t> seed;
  std::optional<std::filesystem::path> replay_run_dir;
  std::optional<std::filesystem::path> faults_file;
  std::optional<std::filesystem::path> ready_file;
};

class Simulator {
 public:
  explicit Simulator(const SimulatorOptions& options);  // binds every endpoint; throws
  ~Simulator();
  // The input config with every endpoint replaced by the URI bound (the ready file's content).
  std::string bound_config_json() const;
  void run();  // until SIGTERM / SIGINT

 private:
  struct Impl;
  std::unique_ptr<Impl> impl_;
};

// Writes `text` to `path` atomically: a temporary file in the same directory, then rename.
void write_file_atomically(const std::filesystem::path& path, const std::string& text);

}  // namespace calbench::simulator
