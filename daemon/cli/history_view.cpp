#include "history_view.hpp"

#include <algorithm>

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
  HistoryReader reader;
  if (!json::sax_parse(text, &reader)) return std::nullopt;
  return std::move(reader.view);
}

}  // namespace calbench::cli
