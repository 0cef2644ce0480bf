#include "calbench/sequences/sequence.hpp"

#include <algorithm>
#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "calbench/instruments/bench_config.hpp"
#include "internal.hpp"

namespace calbench::sequences {
namespace {

std::string join_errors(const std::vector<ValidationError>& errors) {
  std::string out;
  for (const ValidationError& e : errors) out += (out.empty() ? "" : "\n") + e.to_string();
  return out.empty() ? std::string("invalid sequence") : out;
}

// "line 3, column 7" of a byte offset (1-based), for people who do not count bytes.
std::string line_and_column(std::string_view text, std::size_t byte) {
  std::size_t line = 1, column = 1;
  for (std::size_t i = 0; i < byte && i < text.size(); ++i) {
    if (text[i] == '\n') {
      ++line;
      column = 1;
    } else {
      ++column;
    }
  }
  return "line " + std::to_string(line) + ", column " + std::to_string(column);
}

struct Outcome {
  Sequence sequence;
  std::vector<ValidationError> errors;
};

Outcome run(std::string_view json_text, std::string_view source,
            const instruments::BenchConfig& bench) {
  Outcome out;
  nlohmann::json doc;
  try {
    doc = nlohmann::json::parse(json_text);
  } catch (const nlohmann::json::parse_error& e) {
    // nlohmann's byte is 1-based: the byte at which the parser gave up.
    const std::size_t byte = e.byte;
    // what(): "[json.exception.parse_error.101] parse error at line 2, column 13: syntax ...";
    // the line and column are said below, the rest is the parser's reason.
    std::string what = e.what();
    if (const auto cut = what.find(": "); cut != std::string::npos) what = what.substr(cut + 2);
    out.errors.push_back({std::string(source), "",
                          "not valid JSON at byte " + std::to_string(byte) + " (" +
                              line_and_column(json_text, byte == 0 ? 0 : byte - 1) + "): " + what});
    return out;
  }
  out.errors = detail::explain_schema_errors(detail::run_schema(doc), doc, source);
  out.sequence = detail::decode_sequence(doc, bench, source, out.errors);
  out.sequence.json_text = std::string(json_text);
  std::stable_sort(out.errors.begin(), out.errors.end(),
                   [](const ValidationError& a, const ValidationError& b) {
                     return detail::pointer_less(a.pointer, b.pointer);
                   });
  return out;
}

}  // namespace

std::string ValidationError::to_string() const {
  return source + ": " + (pointer.empty() ? "/" : pointer) + ": " + reason;
}

nlohmann::json ValidationError::to_json() const {
  return {{"source", source}, {"pointer", pointer}, {"reason", reason}};
}

SequenceError::SequenceError(std::vector<ValidationError> errors)
    : std::runtime_error(join_errors(errors)), errors_(std::move(errors)) {}

std::string_view to_string(Autozero autozero) {
  switch (autozero) {
    case Autozero::off:
      return "off";
    case Autozero::once:
      return "once";
    case Autozero::on:
      break;
  }
  return "on";
}

std::string_view type_name(const Step& step) {
  static constexpr std::string_view names[] = {"home", "move", "sweep", "dwell", "prompt", "park"};
  static_assert(std::size(names) == std::variant_size_v<Step>);
  return names[step.index()];
}

int Sequence::position_count() const {
  int total = 0;
  for (const Step& step : steps) {
    if (const auto* sweep = std::get_if<SweepStep>(&step)) total += sweep->count;
    if (std::holds_alternative<DwellStep>(step)) total += 1;
  }
  return total;
}

std::vector<ValidationError> validate_sequence(std::string_view json_text, std::string_view source,
                                               const instruments::BenchConfig& bench) {
  return run(json_text, source, bench).errors;
}

Sequence parse_sequence(std::string_view json_text, std::string_view source,
                        const instruments::BenchConfig& bench) {
  Outcome out = run(json_text, source, bench);
  if (!out.errors.empty()) throw SequenceError(std::move(out.errors));
  return std::move(out.sequence);
}

Sequence load_sequence(const std::filesystem::path& file, const instruments::BenchConfig& bench) {
  std::ifstream in(file, std::ios::binary);
  if (!in) throw SequenceError({{file.string(), "", "cannot open the file"}});
  std::ostringstream text;
  text << in.rdbuf();
  if (in.bad()) throw SequenceError({{file.string(), "", "cannot read the file"}});
  return parse_sequence(text.str(), file.string(), bench);
}

}  // namespace calbench::sequences
