#include "calbench/jsonio/parse.hpp"

#include <algorithm>
#include <istream>
#include <iterator>
#include <optional>
#include <utility>
#include <vector>

#include "calbench/jsonio/pointer.hpp"

namespace calbench::jsonio {
namespace {

using nlohmann::detail::position_t;

// nlohmann's what() is "[json.exception.KIND.ID] parse error at line L, column C: REASON" or
// "[json.exception.KIND.ID] REASON": the reason alone.
std::string reason_of(const std::string& what) {
  std::string s = what;
  if (const auto close = s.find("] "); s.rfind("[json.exception.", 0) == 0 && close != s.npos)
    s = s.substr(close + 2);
  if (s.rfind("parse error", 0) == 0)
    if (const auto colon = s.find(": "); colon != s.npos) s = s.substr(colon + 2);
  return s;
}

// The lexer's position after `bytes` characters (nlohmann counts the end of input as one).
position_t position_at(std::string_view text, std::size_t bytes) {
  position_t pos;
  for (std::size_t i = 0; i < bytes; ++i) {
    ++pos.chars_read_total;
    ++pos.chars_read_current_line;
    if (i < text.size() && text[i] == '\n') {
      ++pos.lines_read;
      pos.chars_read_current_line = 0;
    }
  }
  return pos;
}

// How many bytes up to and including the bracket that opens the first container deeper than
// `limit` (the parser got there, so the text before it is valid JSON and a bracket outside a
// string is structure).
std::size_t bytes_to_depth(std::string_view text, int limit) {
  int depth = 0;
  bool in_string = false, escaped = false;
  for (std::size_t i = 0; i < text.size(); ++i) {
    const char c = text[i];
    if (in_string) {
      if (escaped)
        escaped = false;
      else if (c == '\\')
        escaped = true;
      else if (c == '"')
        in_string = false;
    } else if (c == '"') {
      in_string = true;
    } else if (c == '[' || c == '{') {
      if (++depth > limit) return i + 1;
    } else if (c == ']' || c == '}') {
      --depth;
    }
  }
  return text.size();
}

// nlohmann's DOM builder (`Dom`: the plain one, or the one that asks a callback what to keep)
// behind a handler that counts the depth and keeps the path, so that a refusal can say where it
// is.
template <class BasicJson, class Dom = nlohmann::detail::json_sax_dom_parser<BasicJson>>
class BoundedSax {
 public:
  using number_integer_t = typename BasicJson::number_integer_t;
  using number_unsigned_t = typename BasicJson::number_unsigned_t;
  using number_float_t = typename BasicJson::number_float_t;
  using string_t = typename BasicJson::string_t;
  using binary_t = typename BasicJson::binary_t;

  // `dom_arguments`: what Dom takes between the result and allow_exceptions (the callback).
  template <class... DomArguments>
  BoundedSax(BasicJson& result, std::string_view text, DomArguments&&... dom_arguments)
      : dom_(result, std::forward<DomArguments>(dom_arguments)..., false), text_(text) {}

  bool null() { return value() && dom_.null(); }
  bool boolean(bool v) { return value() && dom_.boolean(v); }
  bool number_integer(number_integer_t v) { return value() && dom_.number_integer(v); }
  bool number_unsigned(number_unsigned_t v) { return value() && dom_.number_unsigned(v); }
  bool number_float(number_float_t v, const string_t& s) {
    return value() && dom_.number_float(v, s);
  }
  bool string(string_t& v) { return value() && dom_.string(v); }
  bool binary(binary_t& v) { return value() && dom_.binary(v); }

  bool start_object(std::size_t n) { return open(false) && dom_.start_object(n); }
  bool key(string_t& k) {
    path_.back().key = k;
    return dom_.key(k);
  }
  bool end_object() { return close() && dom_.end_object(); }
  bool start_array(std::size_t n) { return open(true) && dom_.start_array(n); }
  bool end_array() { return close() && dom_.end_array(); }

  bool parse_error(std::size_t bytes, const std::string& token,
                   const nlohmann::detail::exception& ex) {
    const bool overflow = dynamic_cast<const nlohmann::detail::out_of_range*>(&ex) != nullptr;
    // An overflowing number is the next value of the container at hand; say where it begins
    // (the lexer stands on its last digit).
    if (overflow && bytes >= token.size()) bytes -= token.size() - 1;
    fail(overflow ? JsonInputError::overflow_error_id : ex.id, reason_of(ex.what()), pointer(true),
         bytes);
    return false;
  }

  // The error of a failed parse (set whenever sax_parse returned false).
  const std::optional<JsonInputError>& error() const { return error_; }

 private:
  struct Frame {
    bool array = false;
    std::size_t next = 0;  // arrays: index of the next element
    std::string key;       // objects: the last key read
  };

  // Every value, container or not, takes the next index of an enclosing array.
  bool value() {
    if (!path_.empty() && path_.back().array) ++path_.back().next;
    return true;
  }
  bool open(bool array) {
    if (static_cast<int>(path_.size()) >= max_depth) {
      fail(JsonInputError::depth_error_id,
           "nesting deeper than " + std::to_string(max_depth) + " levels", pointer(true),
           bytes_to_depth(text_, max_depth));
      return false;
    }
    value();
    path_.push_back({array, 0, {}});
    return true;
  }
  bool close() {
    path_.pop_back();
    return true;
  }

  // The pointer of the current value; `pending`: the value about to be read (an array's next
  // element) rather than the last one begun.
  std::string pointer(bool pending) const {
    std::string out;
    for (std::size_t i = 0; i < path_.size(); ++i) {
      const Frame& f = path_[i];
      if (f.array) {
        const bool last = i + 1 == path_.size();
        const std::size_t index = last && pending ? f.next : (f.next == 0 ? 0 : f.next - 1);
        out += "/" + std::to_string(index);
      } else {
        out += pointer_of({f.key});
      }
    }
    return out;
  }

  void fail(int id, std::string reason, std::string pointer, std::size_t bytes) {
    const position_t pos = position_at(text_, bytes);
    const auto base = nlohmann::json::parse_error::create(id, pos, reason, nullptr);
    error_.emplace(base, pos.lines_read + 1, pos.chars_read_current_line, std::move(reason),
                   std::move(pointer));
  }

  Dom dom_;
  std::string_view text_;
  std::vector<Frame> path_;
  std::optional<JsonInputError> error_;
};

template <class BasicJson>
BasicJson parse_bounded(std::string_view text) {
  BasicJson result;
  BoundedSax<BasicJson> sax(result, text);
  if (!BasicJson::sax_parse(text, &sax)) throw *sax.error();
  return result;
}

}  // namespace

JsonInputError::JsonInputError(const nlohmann::json::parse_error& base, std::size_t line,
                               std::size_t column, std::string reason, std::string pointer)
    : nlohmann::json::parse_error(base),
      line_(line),
      column_(column),
      reason_(std::move(reason)),
      pointer_(std::move(pointer)) {}

std::string JsonInputError::located() const {
  return std::to_string(line_) + ":" + std::to_string(column_) + ": " + reason_;
}

nlohmann::json parse(std::string_view text) { return parse_bounded<nlohmann::json>(text); }

nlohmann::json parse(std::istream& in) {
  const std::string text((std::istreambuf_iterator<char>(in)), std::istreambuf_iterator<char>());
  return parse(text);
}

nlohmann::ordered_json parse_ordered(std::string_view text) {
  return parse_bounded<nlohmann::ordered_json>(text);
}

nlohmann::json parse_without_member(std::string_view text, std::string_view key) {
  using Json = nlohmann::json;
  const Json::parser_callback_t keep = [key](int, Json::parse_event_t event, Json& parsed) {
    return !(event == Json::parse_event_t::key && parsed.get_ref<const std::string&>() == key);
  };
  Json result;
  BoundedSax<Json, nlohmann::detail::json_sax_dom_callback_parser<Json>> sax(result, text, keep);
  if (!Json::sax_parse(text, &sax)) throw *sax.error();
  return result;
}

nlohmann::json parse_members(std::string_view text,
                             std::span<const std::vector<std::string_view>> kept) {
  using Json = nlohmann::json;
  // A key event's depth counts the containers it is in: 1 for the document's own members.
  const Json::parser_callback_t keep = [kept](int depth, Json::parse_event_t event, Json& parsed) {
    if (event != Json::parse_event_t::key || depth < 1) return true;
    const auto level = std::size_t(depth - 1);
    if (level >= kept.size() || kept[level].empty()) return true;
    const std::string& key = parsed.get_ref<const std::string&>();
    return std::find(kept[level].begin(), kept[level].end(), key) != kept[level].end();
  };
  Json result;
  BoundedSax<Json, nlohmann::detail::json_sax_dom_callback_parser<Json>> sax(result, text, keep);
  if (!Json::sax_parse(text, &sax)) throw *sax.error();
  return result;
}

nlohmann::json parse_or_discarded(std::string_view text, std::string* error) {
  try {
    return parse(text);
  } catch (const JsonInputError& e) {
    if (error) *error = e.located();
    return nlohmann::json(nlohmann::json::value_t::discarded);
  }
}

}  // namespace calbench::jsonio
