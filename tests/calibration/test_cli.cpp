// The calbench CLI as a user runs it: the real executable, its exit codes and messages.
#include <gtest/gtest.h>
#include <sys/wait.h>

#include <cmath>
#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

namespace {

namespace fs = std::filesystem;

const std::string calbench = CALBENCH_BIN;
const std::string example =
    std::string(CALBENCH_SOURCE_DIR) + "/calibration/data/paper-example.csv";

struct CommandResult {
  int exit_code;
  std::string out;
  std::string err;
};

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class Cli : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("calbench-cli-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
  }
  void TearDown() override { fs::remove_all(dir_); }

  CommandResult run(const std::string& args) {
    const fs::path out = dir_ / "stdout", err = dir_ / "stderr";
    const std::string command = calbench + " " + args + " >" + out.string() + " 2>" + err.string();
    const int status = std::system(command.c_str());
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(out), slurp(err)};
  }

  fs::path write(const std::string& name, const std::string& text) {
    const fs::path p = dir_ / name;
    std::ofstream(p) << text;
    return p;
  }

  fs::path dir_;
};

TEST_F(Cli, CalibrateExamplePrintsTheTableAndWritesTheJson) {
  const fs::path json = dir_ / "cal.json";
  const CommandResult r = run("calibrate " + example + " --json " + json.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("108 positions, 540 readings"), std::string::npos) << r.out;
  EXPECT_NE(r.out.find("Three-axis linear model"), std::string::npos);
  EXPECT_NE(r.out.find("Gravity-norm model"), std::string::npos);
  const auto j = nlohmann::json::parse(slurp(json));
  EXPECT_EQ(j["schema"], "calbench.calibration/1");
  EXPECT_NEAR(j["axes"]["Z"]["paper"]["additive_v"].get<double>(), 8.65, 0.005);
  EXPECT_NEAR(j["axes"]["Y"]["tumble"]["scale_factor_v_per_g"].get<double>(), 1.62, 0.001);
  EXPECT_FALSE(fs::exists(json.string() + ".tmp"));
  // The table shows the same numbers as the JSON, beside their labels.
  const auto shown = [&](const char* label, double value) {
    char text[64];
    std::snprintf(text, sizeof text, "%.6f", value);
    const auto at = r.out.find(label);
    return at != std::string::npos && r.out.substr(at, 80).find(text) != std::string::npos;
  };
  EXPECT_TRUE(shown("additive (eq. 3)", j["axes"]["X"]["paper"]["additive_v"].get<double>()))
      << r.out;
  EXPECT_TRUE(shown("multiplicative (eq. 6)",
                    j["axes"]["X"]["paper"]["multiplicative_v_per_g"].get<double>()));
}

// GUM 7.2.6, written out here independently of calibration::round_gum: U to two significant
// digits, the value to the same decimal place.
std::string gum_pair(double value, double u) {
  int exponent = int(std::floor(std::log10(u))) - 1;
  if (std::round(u / std::pow(10.0, exponent)) >= 100) ++exponent;
  const int decimals = std::max(0, -exponent);
  char text[96];
  std::snprintf(text, sizeof text, "%+.*f +/- %.*f", decimals, value, decimals, u);
  return text;
}

TEST_F(Cli, CalibrateTableRoundsAsGum726WithUAndK) {
  const fs::path json = dir_ / "cal.json";
  const CommandResult r = run("calibrate " + example + " --json " + json.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto j = nlohmann::json::parse(slurp(json));
  const auto line_of = [&](const std::string& label, std::size_t from) {
    const auto at = r.out.find("  " + label + " ", from);
    return at == std::string::npos ? std::string() : r.out.substr(at, r.out.find('\n', at) - at);
  };
  for (const char* axis : {"X", "Y", "Z"}) {
    const auto& t = j["axes"][axis]["tumble"];
    const auto& b = t["uncertainty_budget"];
    const std::size_t from = r.out.find(std::string("Axis ") + axis + ":");
    ASSERT_NE(from, std::string::npos);
    for (const auto& [label, key] : std::vector<std::pair<std::string, std::string>>{
             {"scale factor K1", "scale_factor_v_per_g"},
             {"bias at 0 g (K1 K0)", "bias_v"},
             {"bias K0", "bias_g"},
             {"second order K2", "k2_g_per_g2"}}) {
      const std::string line = line_of(label, from);
      const std::string expected = gum_pair(t[key].get<double>(), b[key]["U"].get<double>());
      EXPECT_NE(line.find(expected), std::string::npos)
          << axis << " " << key << ": " << line << " (expected " << expected << ")";
      char k[32];
      std::snprintf(k, sizeof k, "(U, k = %.2f)", b[key]["k"].get<double>());
      EXPECT_NE(line.find(k), std::string::npos) << line;
    }
  }
  // The 12-parameter model: offsets rounded to their standard uncertainties.
  const auto& m = j["matrix"];
  const std::string expected =
      gum_pair(m["offset_v"][0].get<double>(), m["uncertainty"]["offset_v"][0].get<double>());
  EXPECT_NE(r.out.find("u_x = (" + expected + ") V"), std::string::npos) << r.out;
  // No figure carries more digits than its uncertainty: K1's U is 1e-4, so not six decimals.
  char unrounded[32];
  std::snprintf(unrounded, sizeof unrounded, "%+.6f",
                j["axes"]["X"]["tumble"]["scale_factor_v_per_g"].get<double>());
  EXPECT_EQ(line_of("scale factor K1", 0).find(unrounded), std::string::npos) << r.out;
}

TEST_F(Cli, NamedMethodWritesOnlyItsSections) {
  const fs::path json = dir_ / "paper.json";
  ASSERT_EQ(run("calibrate " + example + " --method paper --json " + json.string()).exit_code, 0);
  const auto j = nlohmann::json::parse(slurp(json));
  EXPECT_TRUE(j["axes"]["X"].contains("paper"));
  EXPECT_FALSE(j["axes"]["X"].contains("tumble"));
  EXPECT_FALSE(j.contains("matrix"));
  EXPECT_FALSE(j.contains("norm"));
  const auto h =
      run("calibrate " + example + " --method tumble --harmonics 1 --json " + json.string());
  ASSERT_EQ(h.exit_code, 0) << h.err;
  const auto t = nlohmann::json::parse(slurp(json));
  EXPECT_TRUE(t["axes"]["X"]["tumble"]["k2_g_per_g2"].is_null());
}

TEST_F(Cli, ErrorPathsExitTwoAndSayWhy) {
  struct Case {
    std::string args;
    std::string message;
  };
  const fs::path bad_number = write("bad.csv", "axis,angle_deg,u_x\nX,0,8.5\nX,10,eight\n");
  const fs::path overload =
      write("over.csv", "axis,angle_deg,u_x\nX,0,8.5\nX,10,+9.90000000E+37\n");
  const fs::path one_angle = write("one.csv", "axis,angle_deg,u_x\nX,0,8.5\nX,0,8.6\nX,0,8.4\n");
  const fs::path xsens = write("norm.csv", "u_x,u_y,u_z\n1,2,3\n");
  const std::vector<Case> cases{
      {"calibrate /nonexistent.csv", "/nonexistent.csv: cannot open"},
      {"calibrate " + bad_number.string(),
       bad_number.string() + ":3:3: u_x \"eight\" is not a number"},
      {"calibrate " + overload.string(), ":3:3: u_x is an overload reading"},
      {"calibrate " + one_angle.string(), "one angle"},
      {"calibrate " + example + " --method nonsense", "--method nonsense is not one of"},
      {"calibrate " + xsens.string() + " --method tumble", "no row has an axis under test"},
      {"calibrate " + xsens.string() + " --method norm", "fewer than its 9 parameters"},
      {"calibrate " + xsens.string() + " --method matrix", "matrix model"},
      {"calibrate " + example + " --harmonics 0", "harmonics"},
      {"calibrate", "FILE"},
      {"frobnicate", "A subcommand is required"},
      {"apply " + example, "--calibration"},
      {"apply --calibration " + example + " " + example, "not JSON"},
      {"apply --calibration /nonexistent.json " + example, "cannot open"},
  };
  for (const Case& c : cases) {
    const CommandResult r = run(c.args);
    EXPECT_EQ(r.exit_code, 2) << c.args << "\n" << r.err;
    EXPECT_NE(r.err.find(c.message), std::string::npos) << c.args << "\nstderr: " << r.err;
  }
}

// A sweep of X as the daemon writes readings.csv: one row per position, the mean of 5 samples
// with their sd of 100 uV; `fifth_harmonic_v` adds what a 3-harmonic tumble fit cannot follow.
std::string daemon_sweep_csv(double fifth_harmonic_v = 0) {
  std::string csv =
      "step,position,axis,angle_deg,sweep_deg,index_deg,u_x,u_y,u_z,u_x_sd_v,u_y_sd_v,u_z_sd_v,"
      "samples,f_x_g,f_y_g,f_z_g,time_s\n";
  for (int k = 0; k < 36; ++k) {
    const double a = 10.0 * k * M_PI / 180;
    char row[200];
    std::snprintf(row, sizeof row, "2,%d,X,%d,%d,90,%.12g,,,0.0001,,,5,%.12g,0,%.12g,%d\n", k,
                  10 * k, 90 - 10 * k,
                  8.58 + 1.58 * std::cos(a) + fifth_harmonic_v * std::cos(5 * a), std::cos(a),
                  std::sin(a), k);
    csv += row;
  }
  return csv;
}

// The daemon's readings.csv holds one row per position, the mean of `samples` samples: the
// CLI counts the samples, and the lack-of-fit check compares with their scatter.
TEST_F(Cli, CalibrateADaemonReadingsCsvCountsItsSamples) {
  const std::string csv = daemon_sweep_csv();
  const fs::path json = dir_ / "cal.json";
  const CommandResult r =
      run("calibrate " + write("readings.csv", csv).string() + " --json " + json.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  EXPECT_NE(r.out.find("36 positions, 180 readings"), std::string::npos) << r.out;
  const auto j = nlohmann::json::parse(slurp(json));
  EXPECT_EQ(j["axes"]["X"]["readings"], 180);
  const auto& l = j["axes"]["X"]["tumble"]["lack_of_fit"];
  EXPECT_EQ(l["reference_dof"], 144.0);  // 36 x (5 - 1)
  EXPECT_NE(l["basis"].get<std::string>().find("scatter within positions"), std::string::npos);
  EXPECT_FALSE(l["rejected"].get<bool>());
  // The table gives the verdict too.
  EXPECT_NE(r.out.find("  lack of fit: reduced chi-square "), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(": consistent with the noise (scatter within positions"), std::string::npos)
      << r.out;
}

// A 5th harmonic of 1 mV, which a 3-harmonic tumble fit cannot follow, against a mean's
// scatter of 45 uV: the table says the data reject the model, with the JSON's statistic.
TEST_F(Cli, CalibrateTableSaysWhenTheDataRejectAModel) {
  const std::string csv = daemon_sweep_csv(0.001);
  const fs::path json = dir_ / "cal.json";
  const CommandResult r =
      run("calibrate " + write("readings.csv", csv).string() + " --json " + json.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  const auto l = nlohmann::json::parse(slurp(json))["axes"]["X"]["tumble"]["lack_of_fit"];
  ASSERT_TRUE(l["rejected"].get<bool>());
  char statistic[64];
  std::snprintf(statistic, sizeof statistic, "reduced chi-square %.3g on %.0f dof",
                l["statistic"].get<double>(), l["dof"].get<double>());
  EXPECT_NE(r.out.find(std::string("  lack of fit: ") + statistic), std::string::npos) << r.out;
  EXPECT_NE(r.out.find(": REJECTED by the data"), std::string::npos) << r.out;
}

TEST_F(Cli, UnwritableJsonIsAFailureNotBadInput) {
  const CommandResult r = run("calibrate " + example + " --json /nonexistent-dir/cal.json");
  EXPECT_EQ(r.exit_code, 1);
  EXPECT_NE(r.err.find("/nonexistent-dir/cal.json"), std::string::npos) << r.err;
}

TEST_F(Cli, ApplyWritesCalibratedAccelerations) {
  const fs::path json = dir_ / "cal.json";
  ASSERT_EQ(run("calibrate " + example + " --json " + json.string()).exit_code, 0);
  const fs::path out = dir_ / "calibrated.csv";
  const CommandResult r =
      run("apply --calibration " + json.string() + " " + example + " --output " + out.string());
  ASSERT_EQ(r.exit_code, 0) << r.err;
  std::istringstream csv(slurp(out));
  std::string header, line;
  std::getline(csv, header);
  EXPECT_EQ(header,
            "line,axis,angle_deg,paper_a_x_g,paper_a_y_g,paper_a_z_g,tumble_a_x_g,tumble_a_y_g,"
            "tumble_a_z_g,"
            "matrix_a_x_g,matrix_a_y_g,matrix_a_z_g,norm_a_x_g,norm_a_y_g,norm_a_z_g");
  // First reading: X up at 0 deg; every method must give about +1 g on x and 0 on y.
  std::getline(csv, line);
  std::vector<double> v;
  std::stringstream fields(line);
  std::string field;
  for (int i = 0; std::getline(fields, field, ','); ++i)
    if (i >= 3) v.push_back(std::stod(field));
  ASSERT_EQ(v.size(), 12u);
  EXPECT_NEAR(v[0], 1.0, 2e-3);  // paper x
  EXPECT_NEAR(v[3], 1.0, 5e-4);  // tumble x
  EXPECT_NEAR(v[6], 1.0, 5e-3);  // matrix x
  EXPECT_NEAR(v[7], 0.0, 5e-3);  // matrix y
  EXPECT_NEAR(v[9], 1.0, 5e-3);  // norm x
}

}  // namespace
