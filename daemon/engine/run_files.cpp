#include "run_files.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <cerrno>
#include <cmath>
#include <cstdio>
#include <map>
#include <sstream>
#include <system_error>

#include "calbench/calibration/calibrate.hpp"
#include "calbench/calibration/readings_csv.hpp"
#include "calbench/calibration/result_json.hpp"

namespace calbench::daemon {

namespace {

std::string number(double v) {
  char buffer[40];
  std::snprintf(buffer, sizeof buffer, "%.12g", v);
  return buffer;
}

double mean(const std::vector<double>& v) {
  double s = 0;
  for (double x : v) s += x;
  return s / double(v.size());
}

double std_dev(const std::vector<double>& v) {
  if (v.size() < 2) return std::nan("");
  const double m = mean(v);
  double s = 0;
  for (double x : v) s += (x - m) * (x - m);
  return std::sqrt(s / double(v.size() - 1));
}

}  // namespace

void write_atomically(const std::filesystem::path& path, const std::string& contents) {
  const std::filesystem::path temporary = path.string() + ".tmp";
  // On any failure the temporary goes too: a full disk leaves no stray *.tmp behind.
  const auto fail = [&](int error, int fd) {
    if (fd >= 0) ::close(fd);
    ::unlink(temporary.c_str());
    throw std::system_error(error, std::generic_category(), "cannot write " + path.string());
  };
  const int fd = ::open(temporary.c_str(), O_WRONLY | O_CREAT | O_TRUNC | O_CLOEXEC, 0644);
  if (fd < 0) fail(errno, -1);
  std::size_t written = 0;
  while (written < contents.size()) {
    const ssize_t n = ::write(fd, contents.data() + written, contents.size() - written);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) fail(errno, fd);
    written += std::size_t(n);
  }
  if (::fdatasync(fd) != 0 && errno != EINVAL) fail(errno, fd);  // EINVAL: /dev/null and kin
  if (::close(fd) != 0) fail(errno, -1);
  if (::rename(temporary.c_str(), path.c_str()) != 0) fail(errno, -1);
}

std::string readings_csv_from_journal(const std::vector<nlohmann::json>& records) {
  std::map<std::size_t, const nlohmann::json*> by_position;  // a resumed run may repeat none
  for (const auto& r : records)
    if (r.value("type", "") == "reading") by_position[r.at("position").get<std::size_t>()] = &r;

  std::ostringstream out;
  out << "step,position,axis,angle_deg,sweep_deg,index_deg,u_x,u_y,u_z,u_x_sd_v,u_y_sd_v,u_z_sd_v,"
         "samples,f_x_g,f_y_g,f_z_g,time_s\n";
  for (const auto& [position, rp] : by_position) {
    const nlohmann::json& r = *rp;
    out << r.at("step").get<std::size_t>() << "," << position << ",";
    out << (r.at("axis").is_null() ? "" : r.at("axis").get<std::string>()) << ",";
    out << (r.at("angle_deg").is_null() ? "" : number(r.at("angle_deg").get<double>())) << ",";
    out << number(r.at("measured_deg").value("sweep", 0.0)) << ","
        << number(r.at("measured_deg").value("index", 0.0)) << ",";
    std::string means, sds;
    std::size_t samples = 0;
    for (const char* c : {"u_x", "u_y", "u_z"}) {
      const auto& ch = r.at("channels");
      if (ch.contains(c) && !ch.at(c).at("samples_v").empty()) {
        const auto v = ch.at(c).at("samples_v").get<std::vector<double>>();
        means += number(mean(v));
        sds += v.size() > 1 ? number(std_dev(v)) : "";
        samples = std::max(samples, v.size());
      }
      means += ",";
      sds += ",";
    }
    out << means << sds << samples << ",";
    const auto f = r.at("f_g").get<std::vector<double>>();
    out << number(f[0]) << "," << number(f[1]) << "," << number(f[2]) << ","
        << number(r.at("time_s").get<double>()) << "\n";
  }
  return out.str();
}

std::optional<nlohmann::json> calibrate_readings_csv(const std::string& csv_text,
                                                     std::string* why) {
  return calibrate_readings_csv(csv_text, calibration::CalibrationOptions{}, why);
}

std::optional<nlohmann::json> calibrate_readings_csv(const std::string& csv_text,
                                                     calibration::CalibrationOptions options,
                                                     std::string* why) {
  try {
    std::istringstream in(csv_text);
    const auto positions =
        calibration::group_positions(calibration::parse_readings_csv(in, "readings.csv"));
    resolve_autorange(options.type_b, positions);
    return calibration::to_json(
        calibration::calibrate(positions, calibration::Method::all, options));
  } catch (const std::exception& e) {
    if (why) *why = e.what();
    return std::nullopt;
  }
}

}  // namespace calbench::daemon
