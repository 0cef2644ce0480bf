#include "history_view.hpp"

#include <algorithm>
#include <charconv>
#include <cstdint>

#include "calbench/jsonio/parse.hpp"

namespace calbench::cli {

using nlohmann::json;

const ValueNumbers* ListedAxis::value(std::string_view quantity) const {
  for (const auto& [name, numbers] : values)
    if (name == quantity) return &numbers;
  return nullptr;
}

const ListedAxis* ListedCalibration::axis(std::string_view name) const {
  for (const ListedAxis& a : axes)
    if (a.name == name) return &a;
  return nullptr;
}

namespace {

std::string string_member(const json& j, const char* key) {
  const auto it = j.find(key);
  return it != j.end() && it->is_string() ? it->get<std::string>() : "";
}

std::optional<double> number_member(const json& j, const char* key) {
  const auto it = j.find(key);
  if (it == j.end() || !it->is_number()) return std::nullopt;
  return it->get<double>();
}

ListedCalibration listed_calibration(const json& c) {
  ListedCalibration listed;
  if (!c.is_object()) return listed;
  listed.ended = string_member(c, "ended");
  listed.run = string_member(c, "run");
  listed.bench = string_member(c, "bench");
  const auto values = c.find("values");
  if (values == c.end() || !values->is_object()) return listed;
  for (const auto& [axis, per_axis] : values->items()) {
    if (!per_axis.is_object()) continue;
    ListedAxis a{axis, !per_axis.empty(), {}};
    for (const auto& [quantity, v] : per_axis.items())
      if (v.is_object())
        a.values.emplace_back(quantity,
                              ValueNumbers{number_member(v, "value"), number_member(v, "u"),
                                           number_member(v, "U"), number_member(v, "k")});
    listed.axes.push_back(std::move(a));
  }
  return listed;
}

// One member of the history other than its calibrations, built as nlohmann's parser builds a
// tree: each value into the open array or under the object's last key.
class HistoryTreeBuilder {
 public:
  void start(json& target) {
    target_ = &target;
    open_.clear();
  }
  void value(json v) { *slot() = std::move(v); }
  void open(bool array) {
    json* s = slot();
    *s = array ? json::array() : json::object();
    open_.push_back(s);
  }
  void close() { open_.pop_back(); }
  void key(const std::string& k) { key_ = k; }

 private:
  json* slot() {
    if (open_.empty()) return target_;
    json& top = *open_.back();
    if (top.is_array()) {
      top.push_back(nullptr);
      return &top.back();
    }
    return &top[key_];
  }
  json* target_ = nullptr;
  std::vector<json*> open_;
  std::string key_;
};

// nlohmann's SAX events of the API's history into a HistoryView: the calibrations' members the
// table reads into ListedCalibration, every other member of the history into a tree. A member
// named twice counts as its last, as in nlohmann's tree.
class HistoryReader {
 public:
  using number_integer_t = json::number_integer_t;
  using number_unsigned_t = json::number_unsigned_t;
  using number_float_t = json::number_float_t;
  using string_t = json::string_t;
  using binary_t = json::binary_t;

  HistoryView view;

  bool null() { return scalar(nullptr, std::nullopt, nullptr); }
  bool boolean(bool v) { return scalar(v, std::nullopt, nullptr); }
  bool number_integer(number_integer_t v) { return scalar(v, double(v), nullptr); }
  bool number_unsigned(number_unsigned_t v) { return scalar(v, double(v), nullptr); }
  bool number_float(number_float_t v, const string_t&) { return scalar(v, v, nullptr); }
  bool string(string_t& v) { return scalar(v, std::nullopt, &v); }
  bool binary(binary_t&) { return false; }  // not in JSON text
  bool start_object(std::size_t) { return open(false); }
  bool start_array(std::size_t) { return open(true); }
  bool end_object() { return close(); }
  bool end_array() { return close(); }
  bool key(string_t& k);
  bool parse_error(std::size_t, const std::string&, const nlohmann::detail::exception&) {
    return false;
  }

 private:
  // What an open container is to the history.
  enum class Role { root, tree, calibrations, calibration, values, axis, value, skipped };
  // The members of a calibration, and of a value, that the table reads.
  enum class Field { other, ended, run, bench, values, value, u, expanded_u, k };

  ListedCalibration& calibration() { return view.calibrations.back(); }
  ListedAxis& axis() { return calibration().axes.back(); }
  ValueNumbers& numbers() { return axis().values.back().second; }

  template <class V>
  bool scalar(V&& v, std::optional<double> number, const std::string* text);
  bool open(bool array);
  bool close();

  std::vector<Role> open_;
  HistoryTreeBuilder tree_;
  std::string root_key_, member_name_;
  bool root_key_is_calibrations_ = false;
  Field field_ = Field::other;
};

template <class V>
bool HistoryReader::scalar(V&& v, std::optional<double> number, const std::string* text) {
  if (open_.empty()) {
    view.rest = json(std::forward<V>(v));
    return true;
  }
  switch (open_.back()) {
    case Role::root:
      if (!root_key_is_calibrations_) view.rest[root_key_] = json(std::forward<V>(v));
      break;
    case Role::tree:
      tree_.value(json(std::forward<V>(v)));
      break;
    case Role::calibrations:
      view.calibrations.emplace_back();
      break;
    case Role::calibration:
      if (text && field_ == Field::ended) calibration().ended = *text;
      if (text && field_ == Field::run) calibration().run = *text;
      if (text && field_ == Field::bench) calibration().bench = *text;
      break;
    case Role::value:
      if (number && field_ == Field::value) numbers().value = number;
      if (number && field_ == Field::u) numbers().u = number;
      if (number && field_ == Field::expanded_u) numbers().expanded_u = number;
      if (number && field_ == Field::k) numbers().k = number;
      break;
    case Role::values:  // an axis that is no object: no row
    case Role::axis:    // a quantity that is no object: "-"
    case Role::skipped:
      break;
  }
  return true;
}

bool HistoryReader::key(string_t& k) {
  switch (open_.back()) {
    case Role::root:
      root_key_ = k;
      root_key_is_calibrations_ = k == "calibrations";
      if (root_key_is_calibrations_) view.calibrations.clear();
      break;
    case Role::tree:
      tree_.key(k);
      break;
    case Role::calibration:
      field_ = k == "ended"    ? Field::ended
               : k == "run"    ? Field::run
               : k == "bench"  ? Field::bench
               : k == "values" ? Field::values
                               : Field::other;
      if (field_ == Field::ended) calibration().ended.clear();
      if (field_ == Field::run) calibration().run.clear();
      if (field_ == Field::bench) calibration().bench.clear();
      if (field_ == Field::values) calibration().axes.clear();
      break;
    case Role::values: {
      auto& axes = calibration().axes;
      axes.erase(std::remove_if(axes.begin(), axes.end(),
                                [&](const ListedAxis& a) { return a.name == k; }),
                 axes.end());
      member_name_ = k;
      break;
    }
    case Role::axis: {
      axis().has_members = true;
      auto& values = axis().values;
      values.erase(std::remove_if(values.begin(), values.end(),
                                  [&](const auto& named) { return named.first == k; }),
                   values.end());
      member_name_ = k;
      break;
    }
    case Role::value:
      field_ = k == "value" ? Field::value
               : k == "u"   ? Field::u
               : k == "U"   ? Field::expanded_u
               : k == "k"   ? Field::k
                            : Field::other;
      if (field_ == Field::value) numbers().value.reset();
      if (field_ == Field::u) numbers().u.reset();
      if (field_ == Field::expanded_u) numbers().expanded_u.reset();
      if (field_ == Field::k) numbers().k.reset();
      break;
    case Role::calibrations:
    case Role::skipped:
      break;
  }
  return true;
}

bool HistoryReader::open(bool array) {
  if (static_cast<int>(open_.size()) >= jsonio::max_depth) return false;
  Role role = Role::skipped;
  if (open_.empty()) {
    role = array ? Role::tree : Role::root;
    if (array) {
      tree_.start(view.rest);
      tree_.open(true);
    } else {
      view.rest = json::object();
    }
  } else {
    switch (open_.back()) {
      case Role::root:
        if (root_key_is_calibrations_) {
          role = array ? Role::calibrations : Role::skipped;
        } else {
          role = Role::tree;
          tree_.start(view.rest[root_key_]);
          tree_.open(array);
        }
        break;
      case Role::tree:
        role = Role::tree;
        tree_.open(array);
        break;
      case Role::calibrations:
        view.calibrations.emplace_back();
        role = array ? Role::skipped : Role::calibration;
        break;
      case Role::calibration:
        role = !array && field_ == Field::values ? Role::values : Role::skipped;
        break;
      case Role::values:
        if (!array) {
          calibration().axes.push_back({member_name_, false, {}});
          role = Role::axis;
        }
        break;
      case Role::axis:
        if (!array) {
          axis().values.emplace_back(member_name_, ValueNumbers{});
          role = Role::value;
        }
        break;
      case Role::value:
      case Role::skipped:
        break;
    }
  }
  open_.push_back(role);
  return true;
}

bool HistoryReader::close() {
  if (open_.back() == Role::tree) tree_.close();
  open_.pop_back();
  return true;
}

// JSON text read into a HistoryReader's events as nlohmann's parser would send them, for the
// text the API writes: strings of printable ASCII with the short escapes, numbers a double or a
// 64-bit integer holds. Anything else, valid or not (another escape, a byte beyond ASCII, a
// number out of range, a syntax error), makes it give up: false, and the caller reads the text
// with nlohmann's parser instead.
class PlainJsonScanner {
 public:
  PlainJsonScanner(std::string_view text, HistoryReader& reader) : text_(text), reader_(reader) {}

  bool read() {
    if (!value()) return false;
    skip_space();
    return at_ == text_.size();
  }

 private:
  void skip_space() {
    while (at_ < text_.size() &&
           (text_[at_] == ' ' || text_[at_] == '\n' || text_[at_] == '\r' || text_[at_] == '\t'))
      ++at_;
  }
  bool take(char c) {
    skip_space();
    if (at_ >= text_.size() || text_[at_] != c) return false;
    ++at_;
    return true;
  }
  bool literal(std::string_view word) {
    if (text_.substr(at_, word.size()) != word) return false;
    at_ += word.size();
    return true;
  }

  // A string after its opening quote, into string_.
  bool string_token() {
    string_.clear();
    while (at_ < text_.size()) {
      const char c = text_[at_++];
      const auto u = static_cast<unsigned char>(c);
      if (c == '"') return true;
      if (u < 0x20 || u >= 0x80) return false;
      if (c != '\\') {
        string_.push_back(c);
        continue;
      }
      if (at_ >= text_.size()) return false;
      // The short escapes; a code point (backslash u) or anything else: nlohmann's parser decides.
      static constexpr std::string_view escaped = "\"\\/bfnrt", meant = "\"\\/\b\f\n\r\t";
      const std::size_t which = escaped.find(text_[at_++]);
      if (which == std::string_view::npos) return false;
      string_.push_back(meant[which]);
    }
    return false;
  }

  bool number() {
    const std::size_t start = at_;
    const auto digits = [&] {
      const std::size_t from = at_;
      while (at_ < text_.size() && text_[at_] >= '0' && text_[at_] <= '9') ++at_;
      return at_ - from;
    };
    if (at_ < text_.size() && text_[at_] == '-') ++at_;
    if (at_ < text_.size() && text_[at_] == '0')
      ++at_;
    else if (digits() == 0)
      return false;
    bool integral = true;
    if (at_ < text_.size() && text_[at_] == '.') {
      ++at_;
      if (digits() == 0) return false;
      integral = false;
    }
    if (at_ < text_.size() && (text_[at_] == 'e' || text_[at_] == 'E')) {
      ++at_;
      if (at_ < text_.size() && (text_[at_] == '+' || text_[at_] == '-')) ++at_;
      if (digits() == 0) return false;
      integral = false;
    }
    const char* first = text_.data() + start;
    const char* last = text_.data() + at_;
    if (integral && *first == '-') {
      std::int64_t v = 0;
      const auto [end, ec] = std::from_chars(first, last, v);
      return ec == std::errc() && end == last && reader_.number_integer(v);
    }
    if (integral) {
      std::uint64_t v = 0;
      const auto [end, ec] = std::from_chars(first, last, v);
      return ec == std::errc() && end == last && reader_.number_unsigned(v);
    }
    double v = 0;
    const auto [end, ec] = std::from_chars(first, last, v);
    string_.assign(first, last);
    return ec == std::errc() && end == last && reader_.number_float(v, string_);
  }

  bool value() {
    skip_space();
    if (at_ >= text_.size()) return false;
    switch (text_[at_]) {
      case '{': {
        ++at_;
        if (!reader_.start_object(std::size_t(-1))) return false;
        if (take('}')) return reader_.end_object();
        do {
          if (!take('"') || !string_token() || !reader_.key(string_) || !take(':') || !value())
            return false;
        } while (take(','));
        return take('}') && reader_.end_object();
      }
      case '[': {
        ++at_;
        if (!reader_.start_array(std::size_t(-1))) return false;
        if (take(']')) return reader_.end_array();
        do {
          if (!value()) return false;
        } while (take(','));
        return take(']') && reader_.end_array();
      }
      case '"':
        ++at_;
        return string_token() && reader_.string(string_);
      case 't':
        return literal("true") && reader_.boolean(true);
      case 'f':
        return literal("false") && reader_.boolean(false);
      case 'n':
        return literal("null") && reader_.null();
      default:
        return number();
    }
  }

  std::string_view text_;
  HistoryReader& reader_;
  std::size_t at_ = 0;
  std::string string_;
};

}  // namespace

HistoryView history_view(const json& history) {
  HistoryView view;
  view.rest = history;
  if (!history.is_object()) return view;
  view.rest.erase("calibrations");
  const auto calibrations = history.find("calibrations");
  if (calibrations == history.end() || !calibrations->is_array()) return view;
  view.calibrations.reserve(calibrations->size());
  for (const json& c : *calibrations) view.calibrations.push_back(listed_calibration(c));
  return view;
}

std::optional<HistoryView> read_history_view(std::string_view text) {
  if (HistoryReader plain; PlainJsonScanner(text, plain).read()) return std::move(plain.view);
  HistoryReader reader;
  if (!json::sax_parse(text, &reader)) return std::nullopt;
  return std::move(reader.view);
}

}  // namespace calbench::cli
