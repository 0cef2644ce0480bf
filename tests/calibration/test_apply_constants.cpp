// calbench apply refuses a calibration it cannot invert (a zero constant would write inf, a
// singular sensitivity matrix garbage), naming the file and the key, exit 2.
#include <gtest/gtest.h>
#include <sys/wait.h>
#include <unistd.h>

#include <filesystem>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

namespace {

namespace fs = std::filesystem;
using nlohmann::json;

const std::string example =
    std::string(CALBENCH_SOURCE_DIR) + "/calibration/data/paper-example.csv";

struct Result {
  int exit_code;
  std::string out, err;
};

std::string slurp(const fs::path& p) {
  std::ifstream in(p);
  std::stringstream s;
  s << in.rdbuf();
  return s.str();
}

class ApplyConstants : public ::testing::Test {
 protected:
  void SetUp() override {
    dir_ = fs::temp_directory_path() /
           ("calbench-apply-" + std::to_string(::getpid()) + "-" +
            ::testing::UnitTest::GetInstance()->current_test_info()->name());
    fs::create_directories(dir_);
    const Result r = run("calibrate " + example + " --json " + (dir_ / "good.json").string());
    ASSERT_EQ(r.exit_code, 0) << r.err;
    good_ = json::parse(slurp(dir_ / "good.json"));
    ASSERT_TRUE(good_.contains("matrix"));
  }
  void TearDown() override { fs::remove_all(dir_); }

  Result run(const std::string& args) {
    const fs::path out = dir_ / "stdout", err = dir_ / "stderr";
    const std::string command =
        std::string(CALBENCH_BIN) + " " + args + " >" + out.string() + " 2>" + err.string();
    const int status = std::system(command.c_str());
    return {WIFEXITED(status) ? WEXITSTATUS(status) : -1, slurp(out), slurp(err)};
  }

  // apply with this calibration; the path as given on the command line.
  Result apply(const json& cal, std::string* path = nullptr) {
    const fs::path p = dir_ / "CAL.json";
    std::ofstream(p) << cal.dump(2);
    if (path) *path = p.string();
    return run("apply --calibration " + p.string() + " " + example);
  }

  fs::path dir_;
  json good_;
};

TEST_F(ApplyConstants, TheCalibrationOfTheExampleApplies) {
  const Result r = apply(good_);
  EXPECT_EQ(r.exit_code, 0) << r.err;
  EXPECT_EQ(r.err, "");
  EXPECT_EQ(r.out.find("inf"), std::string::npos);
}

TEST_F(ApplyConstants, ZeroMultiplicativeConstantIsRefused) {
  json cal = good_;
  cal["axes"]["X"]["paper"]["multiplicative_v_per_g"] = 0;
  std::string path;
  const Result r = apply(cal, &path);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(path + ": /axes/X/paper/multiplicative_v_per_g: must be non-zero"),
            std::string::npos)
      << r.err;
  EXPECT_EQ(r.out, "");  // nothing written
}

TEST_F(ApplyConstants, EveryProblemIsReportedAtOnce) {
  json cal = good_;
  cal["axes"]["Y"]["paper"]["multiplicative_v_per_g"] = 0.0;
  cal["axes"]["Z"]["tumble"]["scale_factor_v_per_g"] = -0.0;
  const Result r = apply(cal);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("/axes/Y/paper/multiplicative_v_per_g: must be non-zero"), std::string::npos)
      << r.err;
  EXPECT_NE(r.err.find("/axes/Z/tumble/scale_factor_v_per_g: must be non-zero"), std::string::npos)
      << r.err;
}

TEST_F(ApplyConstants, SingularSensitivityMatrixIsRefused) {
  json cal = good_;
  cal["matrix"]["sensitivity_v_per_g"][2] = cal["matrix"]["sensitivity_v_per_g"][1];  // rank 2
  std::string path;
  const Result r = apply(cal, &path);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find(path + ": /matrix/sensitivity_v_per_g: singular"), std::string::npos)
      << r.err;

  // Nearly singular: condition number about 1.6e14, beyond what double precision inverts.
  cal = good_;
  json& s = cal["matrix"]["sensitivity_v_per_g"];
  for (int c = 0; c < 3; ++c) s[2][c] = s[1][c].get<double>() * (1 + (c == 0 ? 1e-14 : 0.0));
  EXPECT_EQ(apply(cal).exit_code, 2);

  // Badly conditioned but invertible (about 1e6): applied.
  cal = good_;
  cal["matrix"]["sensitivity_v_per_g"] = {{1.6, 0, 0}, {0, 1.6e-6, 0}, {0, 0, 1.6}};
  const Result ok = apply(cal);
  EXPECT_EQ(ok.exit_code, 0) << ok.err;
}

TEST_F(ApplyConstants, ZeroNormScaleIsRefused) {
  json cal = good_;
  if (!cal.contains("norm")) GTEST_SKIP() << "the example has no norm model";
  cal["norm"]["scale_per_g"][1] = 0;
  const Result r = apply(cal);
  EXPECT_EQ(r.exit_code, 2);
  EXPECT_NE(r.err.find("/norm/scale_per_g/1: must be non-zero"), std::string::npos) << r.err;
}

}  // namespace
