#include "calbench/records/run_info.hpp"

#include <fstream>
#include <limits>
#include <tuple>

#include "calbench/base/files.hpp"
#include "calbench/jsonio/parse.hpp"
#include "calbench/jsonio/pointer.hpp"

namespace calbench::records {

using nlohmann::json;

namespace {

// The keys, in one place.
constexpr const char* k_schema = "schema";
constexpr const char* k_id = "id";
constexpr const char* k_state = "state";
constexpr const char* k_queued = "queued";
constexpr const char* k_started = "started";
constexpr const char* k_ended = "ended";
constexpr const char* k_error = "error";
constexpr const char* k_total_positions = "total_positions";
constexpr const char* k_sequence_text = "sequence_text";
constexpr const char* k_sequence = "sequence";
constexpr const char* k_bench = "bench";
constexpr const char* k_instruments = "instruments";
constexpr const char* k_software_version = "software_version";
constexpr const char* k_auto_resumes = "auto_resumes";
constexpr const char* k_equipment = "equipment";

// A JSON Pointer's reference token for `key`, its slash first.
std::string pointer_of(const std::string& key) { return jsonio::pointer_of({key}); }

std::string string_at(const json& v, const std::string& pointer) {
  if (!v.is_string()) throw RecordError(pointer, "expected a string");
  return v.get<std::string>();
}

// A whole number that fits in T (a file's are unsigned; a tree built in code may hold a signed
// one).
template <class T>
T whole_at(const json& v, const std::string& pointer) {
  const bool whole =
      v.is_number_unsigned() || (v.is_number_integer() && v.get<std::int64_t>() >= 0);
  if (!whole || v.get<std::uint64_t>() > std::numeric_limits<T>::max())
    throw RecordError(pointer, "expected a whole number");
  return T(v.get<std::uint64_t>());
}

json object_at(const json& v, const std::string& pointer) {
  if (!v.is_object()) throw RecordError(pointer, "expected an object");
  return v;
}

std::map<std::string, std::string> strings_at(const json& v, const std::string& pointer) {
  if (!v.is_object()) throw RecordError(pointer, "expected an object of strings");
  std::map<std::string, std::string> out;
  for (const auto& [name, value] : v.items())
    out[name] = string_at(value, pointer + pointer_of(name));
  return out;
}

// The bench config: an object, or null when the daemon had none as JSON.
json object_or_null_at(const json& v, const std::string& pointer) {
  return v.is_null() ? json(nullptr) : object_at(v, pointer);
}

// One member of RunInfo: its key and how its value is read (which checks it, the pointer naming
// it in the errors). A std::string member is always written, an optional one only when it holds
// a value.
template <class Member, class Value>
struct Field {
  const char* key;
  Member RunInfo::*member;
  Value (*read)(const json& value, const std::string& pointer);
};

constexpr std::tuple run_info_fields{
    Field{k_schema, &RunInfo::schema, string_at},
    Field{k_id, &RunInfo::id, string_at},
    Field{k_state, &RunInfo::state, string_at},
    Field{k_queued, &RunInfo::queued, string_at},
    Field{k_started, &RunInfo::started, string_at},
    Field{k_ended, &RunInfo::ended, string_at},
    Field{k_error, &RunInfo::error, string_at},
    Field{k_total_positions, &RunInfo::total_positions, whole_at<std::size_t>},
    Field{k_sequence_text, &RunInfo::sequence_text, string_at},
    Field{k_sequence, &RunInfo::sequence, object_at},
    Field{k_bench, &RunInfo::bench, object_or_null_at},
    Field{k_instruments, &RunInfo::instruments, strings_at},
    Field{k_software_version, &RunInfo::software_version, string_at},
    Field{k_auto_resumes, &RunInfo::auto_resumes, whole_at<std::uint32_t>},
    Field{k_equipment, &RunInfo::equipment, object_at},
};

// Reads `value` into the member when `key` is the field's; false when it is not.
template <class Member, class Value>
bool read_field(const Field<Member, Value>& field, const std::string& key, const json& value,
                RunInfo& info) {
  if (key != field.key) return false;
  info.*field.member = field.read(value, pointer_of(key));
  return true;
}

void write_field(json& doc, const char* key, const std::string& value) { doc[key] = value; }
template <class T>
void write_field(json& doc, const char* key, const std::optional<T>& value) {
  if (value) doc[key] = *value;
}

}  // namespace

RunInfo run_info_from_json(const json& doc) {
  if (!doc.is_object()) throw RecordError("", "expected a JSON object");
  RunInfo info;
  info.schema.clear();
  for (const auto& [key, value] : doc.items()) {
    const bool known = std::apply(
        [&](const auto&... field) { return (read_field(field, key, value, info) || ...); },
        run_info_fields);
    if (!known) info.unknown[key] = value;
  }
  return info;
}

json to_json(const RunInfo& info) {
  json doc = info.unknown.is_object() ? info.unknown : json::object();
  std::apply([&](const auto&... field) { (write_field(doc, field.key, info.*field.member), ...); },
             run_info_fields);
  return doc;
}

std::string run_info_text(const RunInfo& info) {
  return to_json(info).dump(2, ' ', false, json::error_handler_t::replace) + "\n";
}

void require_run_keys(const RunInfo& info) {
  if (!info.total_positions)
    throw RecordError(pointer_of(k_total_positions), "expected a whole number of positions");
  if (!info.sequence_text) throw RecordError(pointer_of(k_sequence_text), "expected a string");
}

const json& bench_config_of(const RunInfo& info) {
  if (!info.bench || !info.bench->is_object())
    throw RecordError(pointer_of(k_bench), "expected the bench config the run was submitted to");
  return *info.bench;
}

RunInfoFileError::RunInfoFileError(std::filesystem::path file, std::string pointer,
                                   const std::string& reason)
    : RecordError(pointer, reason),
      file_(std::move(file)),
      message_(file_.string() + ": " + (this->pointer().empty() ? "" : this->pointer() + ": ") +
               reason) {}

RunInfo read_run_info(const std::filesystem::path& path) {
  std::ifstream in(path, std::ios::binary);
  if (!in) throw RunInfoFileError(path, "", "cannot open the file for reading");
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  if (in.bad()) throw RunInfoFileError(path, "", "cannot read the file");
  json doc;
  try {
    doc = jsonio::parse(text);
  } catch (const jsonio::JsonInputError& e) {
    throw RunInfoFileError(path, "", e.located());
  } catch (const json::exception& e) {
    throw RunInfoFileError(path, "", e.what());
  }
  try {
    return run_info_from_json(doc);
  } catch (const RecordError& e) {
    throw RunInfoFileError(path, e.pointer(), e.reason());
  }
}

void write_run_info(const std::filesystem::path& path, const RunInfo& info) {
  base::write_file_atomically(path, run_info_text(info));
}

}  // namespace calbench::records
