// The paper's 3-axis sweep through the real calbench-sim executable (Modbus TCP stages, SCPI
// TCP meters, libmodbus and a plain socket as clients), then the calibration module's matrix
// and tumble fits: the configured sensor comes back within the noise.
#include <arpa/inet.h>
#include <gtest/gtest.h>
#include <modbus/modbus.h>
#include <netinet/in.h>
#include <signal.h>
#include <spawn.h>
#include <sys/socket.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <cstdio>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>
#include <thread>

#include "calbench/calibration/matrix.hpp"
#include "calbench/calibration/tumble.hpp"
#include "calbench/instruments/bench_config.hpp"
#include "test_time.hpp"

extern char** environ;

using namespace calbench;
using calibration::Axis;
using nlohmann::json;

namespace {

struct SimProcess {
  pid_t pid = -1;
  json ready;
  std::filesystem::path dir;

  explicit SimProcess(const json& config) {
    dir = std::filesystem::temp_directory_path() / ("calbench-e2e-" + std::to_string(getpid()));
    std::filesystem::create_directories(dir);
    const auto config_path = dir / "bench.json";
    const auto ready_path = dir / "ready.json";
    std::ofstream(config_path) << config.dump();
    const std::string sim = CALBENCH_SIM;
    std::vector<std::string> args{
        sim,           "--config", config_path.string(), "--ready-file", ready_path.string(),
        "--log-level", "warn"};
    std::vector<char*> argv;
    for (auto& a : args) argv.push_back(a.data());
    argv.push_back(nullptr);
    if (posix_spawn(&pid, sim.c_str(), nullptr, nullptr, argv.data(), environ) != 0)
      throw std::runtime_error("cannot start " + sim);
    const auto deadline =
        std::chrono::steady_clock::now() + calbench::test_support::within(std::chrono::seconds(10));
    while (!std::filesystem::exists(ready_path)) {
      if (std::chrono::steady_clock::now() > deadline) throw std::runtime_error("sim not ready");
      std::this_thread::sleep_for(std::chrono::milliseconds(10));
    }
    std::ifstream in(ready_path);
    in >> ready;
  }
  ~SimProcess() {
    if (pid > 0) {
      kill(pid, SIGTERM);
      int status = 0;
      waitpid(pid, &status, 0);
    }
    std::filesystem::remove_all(dir);
  }
};

std::pair<std::string, int> host_port(const std::string& uri) {
  const auto scheme = uri.find("://") + 3;
  const auto colon = uri.find(':', scheme);
  const auto end = uri.find_first_of("?/", colon);
  return {uri.substr(scheme, colon - scheme), std::stoi(uri.substr(colon + 1, end - colon - 1))};
}

class Socket {
 public:
  explicit Socket(const std::string& uri) {
    const auto [host, port] = host_port(uri);
    fd_ = socket(AF_INET, SOCK_STREAM, 0);
    sockaddr_in a{};
    a.sin_family = AF_INET;
    a.sin_port = htons(static_cast<std::uint16_t>(port));
    inet_pton(AF_INET, host.c_str(), &a.sin_addr);
    if (connect(fd_, reinterpret_cast<sockaddr*>(&a), sizeof a) != 0)
      throw std::runtime_error("connect " + uri);
    timeval tv{5, 0};
    setsockopt(fd_, SOL_SOCKET, SO_RCVTIMEO, &tv, sizeof tv);
  }
  ~Socket() { close(fd_); }
  void send(const std::string& line) {
    const std::string s = line + "\n";
    if (::send(fd_, s.data(), s.size(), 0) != static_cast<ssize_t>(s.size()))
      throw std::runtime_error("send");
  }
  std::string ask(const std::string& line) {
    send(line);
    std::string out;
    char c;
    while (::recv(fd_, &c, 1, 0) == 1 && c != '\n') out += c;
    return out;
  }

 private:
  int fd_ = -1;
};

std::vector<double> parse_values(const std::string& reply) {
  std::vector<double> v;
  std::stringstream ss(reply);
  for (std::string item; std::getline(ss, item, ',');) v.push_back(std::stod(item));
  return v;
}

void move_and_wait(modbus_t* ctx, int unit, double deg) {
  modbus_set_slave(ctx, unit);
  const std::int32_t counts = static_cast<std::int32_t>(std::lround(deg * 1000));
  const std::uint32_t u = static_cast<std::uint32_t>(counts);
  const std::uint16_t target[2] = {static_cast<std::uint16_t>(u >> 16),
                                   static_cast<std::uint16_t>(u & 0xFFFF)};
  ASSERT_EQ(modbus_write_registers(ctx, 0, 2, target), 2);
  ASSERT_EQ(modbus_write_register(ctx, 8, 1), 1);
  std::uint16_t regs[11];
  for (int i = 0; i < 200; ++i) {
    ASSERT_EQ(modbus_read_registers(ctx, 0, 11, regs), 11);
    ASSERT_EQ(regs[10], 0) << "alarm";
    if ((regs[9] & 4) && !(regs[9] & 2)) break;
  }
  ASSERT_TRUE(regs[9] & 4) << "not in position";
  const std::int32_t pos = static_cast<std::int32_t>(std::uint32_t{regs[2]} << 16 | regs[3]);
  ASSERT_EQ(pos, counts);
}

}  // namespace

TEST(SimEndToEnd, PaperSweepThroughTheExecutableRecoversTheSensor) {
  json config =
      json::parse(std::ifstream(std::string(CALBENCH_SOURCE_DIR) + "/config/sim-bench.json"));
  config["time_scale"] = 0;
  config["simulation"]["seed"] = 11;
  SimProcess sim(config);
  const instruments::BenchConfig bench =
      instruments::parse_bench_config(sim.ready.dump(), "ready.json");
  EXPECT_EQ(*bench.time_scale, 0);

  const auto [mb_host, mb_port] = host_port(bench.sweep_stage().endpoint);
  modbus_t* ctx = modbus_new_tcp(mb_host.c_str(), mb_port);
  ASSERT_NE(ctx, nullptr);
  ASSERT_EQ(modbus_connect(ctx), 0);
  for (int unit : {1, 2}) {
    modbus_set_slave(ctx, unit);
    ASSERT_EQ(modbus_write_register(ctx, 8, 2), 1);  // home
  }
  std::vector<std::unique_ptr<Socket>> meters;
  for (const auto& m : bench.meters) {
    meters.push_back(std::make_unique<Socket>(m.endpoint));
    meters.back()->send("*RST;*CLS;CONF:VOLT:DC 10,1e-5;:SAMP:COUN 4");
    ASSERT_EQ(meters.back()->ask("SYST:ERR?"), "+0,\"No error\"");
  }

  std::vector<calibration::Reading> readings;
  std::vector<calibration::Reading> noiseless;
  const calibration::SensorModel& truth = bench.simulation->sensor;
  for (const double index_deg : {0.0, 90.0}) {
    move_and_wait(ctx, 2, index_deg);
    for (int k = 0; k < 36; ++k) {
      const double sweep_deg = 10.0 * k;
      move_and_wait(ctx, 1, sweep_deg);
      const calibration::Vector3 f = bench.specific_force_g(sweep_deg, index_deg);
      std::array<std::vector<double>, 3> samples;
      for (const auto& m : bench.meters) {
        samples[calibration::index_of(m.channel)] =
            parse_values(meters[&m - bench.meters.data()]->ask("READ?"));
        ASSERT_EQ(samples[calibration::index_of(m.channel)].size(), 4u);
      }
      for (int s = 0; s < 4; ++s) {
        calibration::Reading r;
        r.axis_under_test = index_deg == 0 ? Axis::z : Axis::x;
        r.specific_force_g = f;
        for (int c = 0; c < 3; ++c) r.output[c] = samples[c][s];
        readings.push_back(r);
      }
      calibration::Reading clean;
      clean.axis_under_test = index_deg == 0 ? Axis::z : Axis::x;
      clean.specific_force_g = f;
      const calibration::Vector3 u = truth.noiseless_output_v(f);
      for (int c = 0; c < 3; ++c) clean.output[c] = u[c];
      noiseless.push_back(clean);
    }
  }
  modbus_close(ctx);
  modbus_free(ctx);

  const auto positions = calibration::group_positions(readings);
  ASSERT_EQ(positions.size(), 72u);
  const calibration::MatrixFit fit = calibration::fit_matrix(positions);
  // The linear model of the noiseless sensor on the same positions: what the fit must find.
  const calibration::MatrixFit ideal =
      calibration::fit_matrix(calibration::group_positions(noiseless));
  for (int r = 0; r < 3; ++r) {
    EXPECT_NEAR(fit.offset_v[r], ideal.offset_v[r], 5 * fit.offset_uncertainty_v[r] + 1e-6);
    for (int c = 0; c < 3; ++c) {
      EXPECT_NEAR(fit.sensitivity_v_per_g[r][c], ideal.sensitivity_v_per_g[r][c],
                  5 * fit.sensitivity_uncertainty_v_per_g[r][c] + 1e-6)
          << "S[" << r << "][" << c << "]";
      // And the configured sensor itself: sensitivity times the sensing direction.
      const double configured = truth.channel[r].sensitivity_v_per_g * truth.axis_direction[r][c];
      EXPECT_NEAR(fit.sensitivity_v_per_g[r][c], configured,
                  std::max(2e-4, 5 * fit.sensitivity_uncertainty_v_per_g[r][c]))
          << "S[" << r << "][" << c << "]";
    }
    EXPECT_NEAR(fit.offset_v[r], truth.channel[r].offset_v, 2e-3);
  }
  // The x channel from its tumble (index 90): scale factor and K2.
  std::vector<calibration::Position> x_positions;
  for (const auto& p : positions)
    if (p.axis_under_test == Axis::x) x_positions.push_back(p);
  const calibration::TumbleFit tx = calibration::fit_tumble(x_positions, Axis::x);
  for (int r = 0; r < 3; ++r)
    std::printf("u_%c: b = %.5f V (+/- %.1e)  S = [%.5f %.5f %.5f] V/g (+/- %.1e)\n", "xyz"[r],
                fit.offset_v[r], fit.offset_uncertainty_v[r], fit.sensitivity_v_per_g[r][0],
                fit.sensitivity_v_per_g[r][1], fit.sensitivity_v_per_g[r][2],
                fit.sensitivity_uncertainty_v_per_g[r][r]);
  std::printf("tumble x: K1 = %.6f +/- %.1e V/g, K2 = %.5f +/- %.1e g/g^2, residual %.2e V\n",
              tx.scale_factor_v_per_g, tx.uncertainty.scale_factor_v_per_g,
              tx.k2_g_per_g2.value_or(NAN), tx.uncertainty.k2_g_per_g2.value_or(NAN),
              tx.residual_rms_v);
  EXPECT_NEAR(tx.scale_factor_v_per_g, 1.58, 5 * tx.uncertainty.scale_factor_v_per_g + 2e-5);
  ASSERT_TRUE(tx.k2_g_per_g2);
  EXPECT_NEAR(*tx.k2_g_per_g2, 0.002, 5 * tx.uncertainty.k2_g_per_g2.value_or(1) + 2e-5);
}
