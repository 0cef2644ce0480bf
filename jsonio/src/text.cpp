#include "calbench/jsonio/text.hpp"

#include <cctype>
#include <nlohmann/json.hpp>
#include <ostream>
#include <stdexcept>
#include <string>
#include <vector>

namespace calbench::jsonio {
namespace {

// The pretty form of one document, laid out as nlohmann's serializer lays it out: "{" or "[",
// a newline, each member or element on its own line indented one level deeper ("key": value),
// separated by ",", a newline and the closing bracket at the container's own level; "{}" and
// "[]" for empty ones. Negative indent: compact, as dump(-1).
class IndentedWriter {
 public:
  IndentedWriter(std::ostream& out, std::string_view text, int indent)
      : out_(out), text_(text), indent_(indent) {
    buffer_.reserve(2 * flush_size);
  }

  void run() {
    bool need_value = true;
    for (;;) {
      if (flush_due()) flush();
      if (need_value) {
        need_value = value();
        continue;
      }
      if (containers_.empty()) break;
      const bool object = containers_.back();
      const char c = next("',' or the end of the container");
      if (c == ',') {
        ++pos_;
        buffer_ += ',';
        new_line();
        if (object) member_key();
        need_value = true;
      } else if (c == (object ? '}' : ']')) {
        ++pos_;
        containers_.pop_back();
        new_line();
        buffer_ += c;
      } else {
        fail(std::string("expected ',' or '") + (object ? '}' : ']') + "'");
      }
    }
    skip_space();
    if (pos_ != text_.size()) fail("text after the end of the document");
    flush();
  }

 private:
  // One value, or the opening of a non-empty container (up to its first value, which run()
  // reads next: true), so that nesting takes no stack.
  bool value() {
    const char c = next("a value");
    if (c == '{' || c == '[') {
      const char close = c == '{' ? '}' : ']';
      ++pos_;
      if (next(c == '{' ? "a key or '}'" : "a value or ']'") == close) {
        ++pos_;
        buffer_ += c;
        buffer_ += close;
        return false;
      }
      buffer_ += c;
      containers_.push_back(c == '{');
      new_line();
      if (c == '{') member_key();
      return true;
    }
    scalar();
    return false;
  }

  void scalar() {
    const char c = text_[pos_];
    if (c == '"')
      string();
    else if (c == '-' || (c >= '0' && c <= '9'))
      number();
    else if (c == 't')
      literal("true");
    else if (c == 'f')
      literal("false");
    else if (c == 'n')
      literal("null");
    else
      fail(std::string("unexpected '") + c + "'");
  }

  void member_key() {
    if (next("a key") != '"') fail("expected a key");
    string();
    if (next("':'") != ':') fail("expected ':'");
    ++pos_;
    buffer_ += indent_ >= 0 ? ": " : ":";
  }

  void string() {
    std::size_t i = pos_ + 1;
    for (;;) {
      if (i >= text_.size()) fail("unterminated string");
      const unsigned char c = static_cast<unsigned char>(text_[i]);
      if (c == '"') break;
      if (c < 0x20) fail("control character in a string", i);
      if (c != '\\') {
        ++i;
        continue;
      }
      if (i + 1 >= text_.size()) fail("unterminated string");
      const char e = text_[i + 1];
      if (e == 'u') {
        for (std::size_t k = i + 2; k < i + 6; ++k)
          if (k >= text_.size() || !std::isxdigit(static_cast<unsigned char>(text_[k])))
            fail("bad \\u escape", i);
        i += 6;
      } else if (std::string_view("\"\\/bfnrt").find(e) != std::string_view::npos) {
        i += 2;
      } else {
        fail("bad escape", i);
      }
    }
    buffer_.append(text_.substr(pos_, i + 1 - pos_));
    pos_ = i + 1;
  }

  // -? (0 | [1-9][0-9]*) (. [0-9]+)? ([eE] [+-]? [0-9]+)?
  void number() {
    std::size_t i = pos_;
    const auto digits = [&] {
      const std::size_t start = i;
      while (i < text_.size() && text_[i] >= '0' && text_[i] <= '9') ++i;
      if (i == start) fail("bad number", i);
    };
    if (text_[i] == '-') ++i;
    if (i < text_.size() && text_[i] == '0')
      ++i;
    else
      digits();
    if (i < text_.size() && text_[i] == '.') {
      ++i;
      digits();
    }
    if (i < text_.size() && (text_[i] == 'e' || text_[i] == 'E')) {
      ++i;
      if (i < text_.size() && (text_[i] == '+' || text_[i] == '-')) ++i;
      digits();
    }
    buffer_.append(text_.substr(pos_, i - pos_));
    pos_ = i;
  }

  void literal(std::string_view word) {
    if (text_.substr(pos_, word.size()) != word) fail("bad literal");
    buffer_.append(word);
    pos_ += word.size();
  }

  void new_line() {
    if (indent_ < 0) return;
    buffer_ += '\n';
    buffer_.append(containers_.size() * std::size_t(indent_), ' ');
  }

  void skip_space() {
    while (pos_ < text_.size() && (text_[pos_] == ' ' || text_[pos_] == '\n' ||
                                   text_[pos_] == '\r' || text_[pos_] == '\t'))
      ++pos_;
  }

  // The next character that is not whitespace, left unread.
  char next(const char* expected) {
    skip_space();
    if (pos_ >= text_.size()) fail(std::string("truncated: expected ") + expected);
    return text_[pos_];
  }

  [[noreturn]] void fail(const std::string& why) { fail(why, pos_); }
  [[noreturn]] void fail(const std::string& why, std::size_t at) {
    throw std::runtime_error("JSON text, byte " + std::to_string(at) + ": " + why);
  }

  // Written in pieces of about 32 KiB rather than a token at a time; the buffer grows past its
  // reserve only for a string longer than that.
  static constexpr std::size_t flush_size = 32768;
  bool flush_due() const { return buffer_.size() >= flush_size; }
  void flush() {
    out_.write(buffer_.data(), std::streamsize(buffer_.size()));
    buffer_.clear();
  }

  std::ostream& out_;
  std::string_view text_;
  int indent_;
  std::size_t pos_ = 0;
  std::vector<bool> containers_;  // open containers, innermost last: true for an object
  std::string buffer_;
};

// The pointer of the value at hand, kept as one string: each open container remembers the
// length of its own pointer, to which its keys and indices are appended in turn.
class NumberWalk {
 public:
  using json = nlohmann::json;
  using Visit = std::function<void(const std::string&, double)>;

  explicit NumberWalk(const Visit& visit) : visit_(visit) {}

  bool null() { return element(); }
  bool boolean(bool) { return element(); }
  bool number_integer(json::number_integer_t v) { return number(static_cast<double>(v)); }
  bool number_unsigned(json::number_unsigned_t v) { return number(static_cast<double>(v)); }
  bool number_float(json::number_float_t v, const json::string_t&) { return number(v); }
  bool string(json::string_t&) { return element(); }
  bool binary(json::binary_t&) { return element(); }
  bool start_object(std::size_t) { return open(false); }
  bool key(json::string_t& k) {
    pointer_.resize(containers_.back().pointer_length);
    pointer_ += '/';
    pointer_ += k;
    return true;
  }
  bool end_object() { return close(); }
  bool start_array(std::size_t) { return open(true); }
  bool end_array() { return close(); }
  bool parse_error(std::size_t position, const std::string&, const nlohmann::detail::exception& e) {
    throw std::runtime_error("JSON text, byte " + std::to_string(position) + ": " + e.what());
  }

 private:
  struct Container {
    bool array;
    std::size_t next_index;
    std::size_t pointer_length;
  };

  // Every value, container or not, takes the next index of an enclosing array.
  bool element() {
    if (!containers_.empty() && containers_.back().array) {
      Container& c = containers_.back();
      pointer_.resize(c.pointer_length);
      pointer_ += '/';
      pointer_ += std::to_string(c.next_index++);
    }
    return true;
  }
  bool number(double v) {
    element();
    visit_(pointer_, v);
    return true;
  }
  bool open(bool array) {
    element();
    containers_.push_back({array, 0, pointer_.size()});
    return true;
  }
  bool close() {
    pointer_.resize(containers_.back().pointer_length);
    containers_.pop_back();
    return true;
  }

  const Visit& visit_;
  std::string pointer_;
  std::vector<Container> containers_;
};

}  // namespace

void write_indented(std::ostream& out, std::string_view compact_json, int indent) {
  IndentedWriter(out, compact_json, indent).run();
}

void for_each_number(std::string_view json_text,
                     const std::function<void(const std::string& pointer, double value)>& visit) {
  NumberWalk walk(visit);
  nlohmann::json::sax_parse(json_text, &walk);
}

}  // namespace calbench::jsonio
