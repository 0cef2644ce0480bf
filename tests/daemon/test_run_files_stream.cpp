// The run's files that grow with it are written as they are made (report.html, a rebuilt
// readings.csv): byte for byte what building them in memory gives.
#include <gtest/gtest.h>

#include <unistd.h>

#include <algorithm>
#include <memory>
#include <optional>
#include <ostream>
#include <sstream>
#include <system_error>

#include "calbench/base/files.hpp"
#include "calbench/calibration/result_json.hpp"
#include "calbench/records/journal.hpp"
#include "engine/run_files.hpp"
#include "fake_bench.hpp"
#include "run/file_sinks.hpp"

namespace calbench::daemon::testing {
namespace {

using nlohmann::json;

std::string streamed_csv(const fs::path& journal, const JournalDerived& derived) {
  std::string out;
  stream_readings_csv(journal, derived, [&](std::string_view piece) { out += piece; });
  return out;
}

// The value of a row of the report's identification table.
std::string row_of(const std::string& html, const std::string& header) {
  const std::string open = "<tr><th>" + header + "</th><td class='l'>";
  const auto at = html.find(open);
  if (at == std::string::npos) return "";
  const auto from = at + open.size();
  return html.substr(from, html.find("</td>", from) - from);
}

TEST(RunFilesStream, TheReportWrittenAtTheEndIsTheOneBuiltInMemoryByteForByte) {
  EngineRun r("stream-report");
  const RunSnapshot s = r.run();
  ASSERT_EQ(s.state, RunState::completed) << s.last_error;
  const fs::path journal = r.dir / "journal.jsonl";

  // As the run's end made them before they were streamed: the journal's readings.csv text and
  // the page in one string.
  JournalDerived whole = derive_from_journal(journal);
  const std::string csv = whole.readings_csv;
  EXPECT_EQ(std::count(csv.begin(), csv.end(), '\n'), 19) << "the header and 18 rows";
  EXPECT_EQ(slurp(r.dir / "readings.csv"), csv);
  json run = json::parse(slurp(r.dir / "run.json"));
  const std::string html = slurp(r.dir / "report.html");
  // run.json is written again after the end record, with a later time.
  ASSERT_FALSE(row_of(html, "ended").empty());
  run["ended"] = row_of(html, "ended");
  const json calibration = json::parse(slurp(r.dir / "calibration.json"));
  // calibration.json is serialized straight to its file, as dump(2) and a newline make it.
  EXPECT_EQ(slurp(r.dir / "calibration.json"), calibration.dump(2) + "\n");
  // And the journal's sweep_complete line holds it as the record's own JSON would.
  for (const records::Record& record : records::read_journal(journal).records)
    if (record.get<records::SweepComplete>()) {
      EXPECT_EQ(records::to_line(record),
                records::to_json(record).dump(-1, ' ', false, json::error_handler_t::replace));
    }
  EXPECT_EQ(r.records_of("sweep_complete").back()["calibration"], calibration);
  const std::string in_memory = report_html(run, csv, calibration, report_data(std::move(whole)));
  EXPECT_EQ(html.size(), in_memory.size());
  EXPECT_TRUE(html == in_memory) << "report.html differs from the page built in memory";
  // It holds the per-position tables that grow with the run: every reading, every residual.
  EXPECT_NE(html.find("<pre>" + csv.substr(0, csv.find('\n'))), std::string::npos);
  EXPECT_NE(html.find("/axes/X/tumble/residuals/5/residual_v"), std::string::npos);

  // The same streamed by hand from a journal read without its rows.
  const JournalDerived lean = derive_from_journal(
      journal,
      DeriveOptions{.readings_csv = false, .calibration_rows = false, .calibration = false});
  EXPECT_TRUE(lean.readings_csv.empty());
  EXPECT_TRUE(lean.calibration_rows.empty());
  EXPECT_TRUE(lean.readings_in_position_order);
  EXPECT_TRUE(lean.summary.calibration.is_null()) << "not kept, not even parsed";
  EXPECT_EQ(lean.summary.records, records::read_journal(journal).records.size());
  EXPECT_EQ(lean.summary.measured_count, 18u);
  EXPECT_EQ(std::count(lean.is_reading.begin(), lean.is_reading.end(), true), 18);
  EXPECT_EQ(lean.is_reading.size(), lean.summary.records);
  EXPECT_EQ(streamed_csv(journal, lean), csv);
  const fs::path copy = r.dir / "report-copy.html";
  base::write_file_atomically(copy, [&](std::ostream& out) {
    write_report_html(out, run, readings_csv_source(journal, lean), &calibration,
                      report_data(derive_from_journal(journal)));
  });
  EXPECT_TRUE(slurp(copy) == in_memory);
  // And from the calibration's compact text, as the engine keeps it (read without a tree of
  // its residuals: the figures' series and the annex are walks over the text).
  const std::string text = calibration.dump();
  std::ostringstream from_text;
  write_report_html(from_text, run, readings_csv_source(journal, lean), &text,
                    report_data(derive_from_journal(journal)));
  EXPECT_TRUE(from_text.str() == in_memory) << "the report from the text differs";
}

// The page of ReportFile::end on the run's directory, for the run's calibration `ending`; the
// sink is handed `handed` first (its records, as the recorder hands them on).
std::string report_file_page(const fs::path& dir, std::optional<std::size_t> last_position,
                             const std::vector<JournaledRecord>& handed,
                             const RunCalibration& ending_calibration) {
  ReportFile sink(dir, last_position);
  for (const JournaledRecord& record : handed) sink.record(record);
  RunEnding ending;
  ending.calibration = ending_calibration;
  sink.end(ending);
  return slurp(dir / "report.html");
}

TEST(RunFilesStream, TheReportAtTheEndFromTheLastSweepsTypedValueIsThePageOfItsText) {
  EngineRun r("report-kept");
  ASSERT_EQ(r.run().state, RunState::completed);
  const std::vector<records::Record> records =
      records::read_journal(r.dir / "journal.jsonl").records;
  const auto sweep_at = std::find_if(records.rbegin(), records.rend(), [](const auto& record) {
    return record.template get<records::SweepComplete>() != nullptr;
  });
  ASSERT_NE(sweep_at, records.rend());
  const records::SweepComplete& sweep = *sweep_at->get<records::SweepComplete>();
  ASSERT_EQ(sweep.last_position, r.records_of("reading").size() - 1) << "the plan's last";
  // The calibration as the calibrator hands it over: its text, and the typed value it was made of.
  const auto text = std::make_shared<const std::string>(
      sweep.calibration.dump(-1, ' ', false, json::error_handler_t::replace));
  const auto typed = std::make_shared<const calibration::CalibrationResult>(
      calibration::calibration_from_json_text(*text));
  const RunCalibration handed{typed, text};
  const JournaledRecord sweep_record{
      records::Record{records::SweepComplete{sweep.step, sweep.first_position, sweep.last_position,
                                             nullptr, std::nullopt},
                      ""},
      handed};
  const RunCalibration text_only{nullptr, text};

  const std::string of_text = report_file_page(r.dir, std::nullopt, {}, text_only);
  ASSERT_NE(of_text.find("/axes/"), std::string::npos);
  // Kept from the sweep's record (the end hands over the same text, without the typed value).
  EXPECT_TRUE(report_file_page(r.dir, sweep.last_position, {sweep_record}, text_only) == of_text);
  // Computed at the end, handed over with its typed value.
  EXPECT_TRUE(report_file_page(r.dir, std::nullopt, {}, handed) == of_text);

  // Which value the page is made of: one that differs from its text shows.
  calibration::CalibrationResult marked = *typed;
  marked.partial = calibration::PartialRun{1, 2};
  const JournaledRecord marked_record{
      sweep_record.record,
      RunCalibration{std::make_shared<const calibration::CalibrationResult>(marked), text}};
  EXPECT_FALSE(report_file_page(r.dir, sweep.last_position, {marked_record}, text_only) == of_text)
      << "the sweep's typed value is the page's";
  // Not kept: a sweep that does not end at the plan's last position, a reading after it, another
  // calibration at the end.
  EXPECT_TRUE(report_file_page(r.dir, sweep.last_position + 1, {marked_record}, text_only) ==
              of_text);
  const auto reading_at = std::find_if(records.begin(), records.end(), [](const auto& record) {
    return record.template get<records::Reading>() != nullptr;
  });
  ASSERT_NE(reading_at, records.end());
  const JournaledRecord reading{*reading_at, {}};
  EXPECT_TRUE(report_file_page(r.dir, sweep.last_position, {marked_record, reading}, text_only) ==
              of_text);
  const RunCalibration other_text{nullptr, std::make_shared<const std::string>(*text)};
  EXPECT_TRUE(report_file_page(r.dir, sweep.last_position, {marked_record}, other_text) == of_text);
}

TEST(RunFilesStream, ReadingsOutOfPositionOrderStreamAsTheLastOfEachPositionInPositionOrder) {
  EngineRun r("stream-order");
  ASSERT_EQ(r.run().state, RunState::completed);
  const fs::path journal = r.dir / "journal.jsonl";
  // A journal whose readings came out of order, one position twice (the last one counts).
  const records::JournalContents contents = records::read_journal(journal);
  std::vector<records::Record> shuffled;
  for (const records::Record& record : contents.records)
    if (!record.get<records::Reading>()) shuffled.push_back(record);
  std::vector<records::Record> readings;
  for (const records::Record& record : contents.records)
    if (record.get<records::Reading>()) readings.push_back(record);
  ASSERT_EQ(readings.size(), 18u);
  for (std::size_t k = readings.size(); k-- > 0;) shuffled.push_back(readings[k]);
  records::Record again = readings[4];
  std::get<records::Reading>(again.body).channels[0]->samples_v.at(0) += 0.125;
  shuffled.push_back(again);
  const fs::path out_of_order = r.dir / "shuffled.jsonl";
  {
    records::JournalWriter writer(out_of_order);
    for (const records::Record& record : shuffled) writer.append(record);
  }
  const JournalDerived whole = derive_from_journal(out_of_order);
  EXPECT_FALSE(whole.readings_in_position_order);
  EXPECT_EQ(whole.readings_csv, derive_from_records(shuffled).readings_csv);
  EXPECT_NE(whole.readings_csv, slurp(r.dir / "readings.csv")) << "position 4 changed";
  const JournalDerived lean = derive_from_journal(out_of_order, DeriveOptions{false, false});
  EXPECT_EQ(streamed_csv(out_of_order, lean), whole.readings_csv);

  // Records appended after the journal was read are not in its text.
  {
    records::JournalWriter writer(out_of_order);
    writer.append(readings[2]);
  }
  EXPECT_EQ(streamed_csv(out_of_order, lean), whole.readings_csv);
}

TEST(RunFilesStream, TheReaderPassesOverASweepsLineOnlyWhenAskedAndReadsTheRestAlike) {
  EngineRun r("stream-reader");
  ASSERT_EQ(r.run().state, RunState::completed);
  const records::JournalContents contents = records::read_journal(r.dir / "journal.jsonl");
  std::size_t sweeps = 0;
  records::JournalReader reader(r.dir / "journal.jsonl");
  for (const records::Record& expected : contents.records) {
    const auto record = reader.next_without_calibrations();
    ASSERT_TRUE(record);
    if (expected.get<records::SweepComplete>()) {
      ++sweeps;
      EXPECT_EQ(*record, (records::Record{records::SweepComplete{}, ""}));
      EXPECT_FALSE(expected.get<records::SweepComplete>()->calibration.is_null());
    } else {
      EXPECT_EQ(*record, expected);
    }
  }
  EXPECT_FALSE(reader.next_without_calibrations());
  EXPECT_EQ(sweeps, 3u);
  EXPECT_EQ(reader.records_read(), contents.records.size());
}

TEST(RunFilesStream, AStreamedFileThatCannotBeWrittenLeavesTheOldOneAndNoTemporary) {
  const fs::path dir =
      fs::temp_directory_path() / ("calbench-stream-write-" + std::to_string(::getpid()));
  fs::remove_all(dir);
  fs::create_directories(dir);
  const fs::path path = dir / "report.html";
  base::write_file_atomically(path, std::string("old\n"));
  const std::string big(300000, 'x');  // more than the stream's buffer
  // The disk is full: the error names the file.
  fs::create_symlink("/dev/full", dir / "report.html.tmp");
  try {
    base::write_file_atomically(path, [&](std::ostream& out) { out << big; });
    ADD_FAILURE() << "no error on a full disk";
  } catch (const std::system_error& e) {
    EXPECT_EQ(e.code().value(), ENOSPC);
    EXPECT_NE(std::string(e.what()).find(path.string()), std::string::npos) << e.what();
  }
  EXPECT_EQ(slurp(path), "old\n");
  EXPECT_FALSE(fs::exists(fs::symlink_status(dir / "report.html.tmp")));
  // The writer fails half-way: its error comes out, the old file stays.
  EXPECT_THROW(base::write_file_atomically(path,
                                           [&](std::ostream& out) {
                                             out << big;
                                             throw std::runtime_error("no calibration");
                                           }),
               std::runtime_error);
  EXPECT_EQ(slurp(path), "old\n");
  EXPECT_FALSE(fs::exists(dir / "report.html.tmp"));
  base::write_file_atomically(path, [&](std::ostream& out) { out << big << "\n"; });
  EXPECT_EQ(slurp(path), big + "\n");
  fs::remove_all(dir);
}

}  // namespace
}  // namespace calbench::daemon::testing
