#include "run_files.hpp"

#include <fcntl.h>
#include <unistd.h>

#include <algorithm>
#include <cerrno>
#include <fstream>
#include <map>
#include <ostream>
#include <sstream>
#include <system_error>

#include "calbench/base/files.hpp"
#include "calbench/calibration/calibrate.hpp"
#include "calbench/calibration/readings_csv.hpp"
#include "calbench/calibration/reproducibility.hpp"
#include "calbench/calibration/result_json.hpp"
#include "calbench/jsonio/text.hpp"
#include "calbench/records/journal.hpp"

namespace calbench::daemon {

ReadingsCsv::ReadingsCsv(std::filesystem::path path, const std::string& expected)
    : path_(std::move(path)) {
  if (base::read_file(path_) != expected) base::write_file_atomically(path_, expected);
  size_ = off_t(expected.size());
}

// Opened for each append: rows cost one open, write, fdatasync and close, whatever the run's
// length, and a file replaced behind the daemon's back is written where its name points.
void ReadingsCsv::append(std::span<const records::Reading> readings) {
  std::string row;
  for (const records::Reading& reading : readings) row += records::readings_csv_row(reading);
  const int fd = ::open(path_.c_str(), O_WRONLY | O_APPEND | O_CLOEXEC);
  const auto fail = [&](int error) {
    if (fd >= 0) {
      // The row goes whole or not at all: the file keeps ending with a complete row.
      if (::ftruncate(fd, size_) == 0) ::fdatasync(fd);
      ::close(fd);
    }
    throw std::system_error(error, std::generic_category(), "cannot write " + path_.string());
  };
  if (fd < 0) fail(errno);
  std::size_t written = 0;
  while (written < row.size()) {
    const ssize_t n = ::write(fd, row.data() + written, row.size() - written);
    if (n < 0 && errno == EINTR) continue;
    if (n < 0) fail(errno);
    written += std::size_t(n);
  }
  if (::fdatasync(fd) != 0 && errno != EINVAL) fail(errno);
  if (::close(fd) != 0)
    throw std::system_error(errno, std::generic_category(), "cannot write " + path_.string());
  size_ += off_t(row.size());
}

std::string readings_csv_text(std::span<const records::Reading> readings) {
  std::string out(records::readings_csv_header());
  for (const records::Reading& r : readings) out += records::readings_csv_row(r);
  return out;
}

namespace {

// One pass over the records: only the sweep readings' rows are kept per position (a resumed run
// may repeat none, and the last one journaled wins); dwell readings are kept whole for the
// report's noise figures.
struct Deriving {
  DeriveOptions options;
  JournalDerived d;
  std::map<std::size_t, std::string> rows;
  std::map<std::size_t, calibration::Reading> calibration_rows;
  std::optional<std::size_t> last_position;

  void add(const records::Record& record) {
    d.summary.add(record);
    if (!options.calibration) d.summary.calibration = nullptr;
    const auto* r = record.get<records::Reading>();
    if (!options.readings_csv) d.is_reading.push_back(r != nullptr);
    if (!r) return;
    if (last_position && r->position <= *last_position) d.readings_in_position_order = false;
    last_position = r->position;
    if (options.readings_csv) rows[r->position] = records::readings_csv_row(*r);
    if (options.calibration_rows) calibration_rows[r->position] = records::calibration_row(*r, 0);
    if (r->dwell) {
      std::erase_if(d.dwell_readings,
                    [&](const records::Reading& o) { return o.position == r->position; });
      d.dwell_readings.push_back(*r);
      return;
    }
    d.any_sweep = true;
    if (!r->f_g) return;
    // Every sweep reading journaled counts, as in the report before the records library.
    for (calibration::Axis c : calibration::all_axes) {
      const auto k = std::size_t(calibration::index_of(c));
      const double f = (*r->f_g)[k];
      if (const auto& ch = r->channels[k]; ch && !ch->samples_v.empty())
        d.swept[records::channel_key(c)].add(f, records::mean_of(ch->samples_v));
      if (const auto& ch = r->reference_channels[k]; ch && !ch->samples_v.empty())
        d.swept[records::reference_key(c)].add(f, records::mean_of(ch->samples_v));
    }
  }

  JournalDerived finish() && {
    d.bench = d.summary.bench;
    if (options.readings_csv) {
      d.readings_csv = std::string(records::readings_csv_header());
      for (const auto& [position, row] : rows) d.readings_csv += row;
    }
    std::size_t line = 2;  // the header is line 1
    for (auto& [position, row] : calibration_rows) {
      row.source_line = line++;
      d.calibration_rows.push_back(row);
    }
    return std::move(d);
  }
};

}  // namespace

JournalDerived derive_from_journal(const std::filesystem::path& journal, DeriveOptions options) {
  Deriving deriving;
  deriving.options = options;
  records::JournalReader reader(journal);
  // Without its calibration, a sweep's record needs no parsing: it holds nothing else here.
  while (auto record = options.calibration ? reader.next() : reader.next_without_calibrations())
    deriving.add(*record);
  return std::move(deriving).finish();
}

JournalDerived derive_from_records(std::span<const records::Record> records,
                                   DeriveOptions options) {
  Deriving deriving;
  deriving.options = options;
  for (const records::Record& record : records) deriving.add(record);
  return std::move(deriving).finish();
}

void stream_readings_csv(const std::filesystem::path& journal, const JournalDerived& derived,
                         const TextSink& sink) {
  if (!derived.readings_csv.empty()) return sink(derived.readings_csv);  // made already
  sink(records::readings_csv_header());
  std::map<std::size_t, std::string> rows;  // only when out of order: by position, last wins
  records::JournalReader reader(journal);
  for (std::size_t n = 0; n < derived.summary.records; ++n) {
    if (n < derived.is_reading.size() && !derived.is_reading[n]) {
      if (!reader.skip()) break;
      continue;
    }
    const auto record = reader.next();
    if (!record) break;
    const auto* r = record->get<records::Reading>();
    if (!r) continue;
    if (derived.readings_in_position_order)
      sink(records::readings_csv_row(*r));
    else
      rows[r->position] = records::readings_csv_row(*r);
  }
  for (const auto& [position, row] : rows) sink(row);
}

TextSource readings_csv_source(const std::filesystem::path& journal,
                               const JournalDerived& derived) {
  JournalDerived shape;  // what the second pass needs: no record, no row
  shape.summary.records = derived.summary.records;
  shape.readings_in_position_order = derived.readings_in_position_order;
  shape.readings_csv = derived.readings_csv;
  shape.is_reading = derived.is_reading;
  return [journal, shape = std::move(shape)](const TextSink& sink) {
    stream_readings_csv(journal, shape, sink);
  };
}

std::optional<nlohmann::json> calibrate_rows(std::span<const calibration::Reading> rows,
                                             std::string* why) {
  return calibrate_rows(rows, calibration::CalibrationOptions{}, why);
}

std::optional<nlohmann::json> calibrate_rows(std::span<const calibration::Reading> rows,
                                             calibration::CalibrationOptions options,
                                             std::string* why) {
  try {
    const auto positions = calibration::group_positions(rows);
    resolve_autorange(options.type_b, positions);
    calibration::CalibrationResult result =
        calibration::calibrate(positions, calibration::Method::all, options);
    calibration::add_reproducibility(result, rows, options);  // where the rows remount the sensor
    return calibration::to_json(result);
  } catch (const std::exception& e) {
    if (why) *why = e.what();
    return std::nullopt;
  }
}

void write_calibration_json(const std::filesystem::path& path, std::string_view calibration_text) {
  base::write_file_atomically(path, [&](std::ostream& out) {
    jsonio::write_indented(out, calibration_text, 2);
    out << "\n";
  });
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
    return calibrate_rows(calibration::parse_readings_csv(in, "readings.csv"), std::move(options),
                          why);
  } catch (const std::exception& e) {
    if (why) *why = e.what();
    return std::nullopt;
  }
}

void SweptSums::add(double x, double y) {
  n += 1;
  sx += x;
  sy += y;
  sxx += x * x;
  sxy += x * y;
}

std::optional<double> SweptSums::slope() const {
  const double var = sxx - sx * sx / std::max(n, 1.0);
  if (n < 4 || !(var > 0.5)) return std::nullopt;  // the channel must have turned through g
  return (sxy - sx * sy / n) / var;
}

ReportData report_data(JournalDerived&& derived) {
  return {std::move(derived.bench), std::move(derived.dwell_readings), std::move(derived.swept),
          derived.any_sweep, std::move(derived.summary.conditions)};
}

}  // namespace calbench::daemon
