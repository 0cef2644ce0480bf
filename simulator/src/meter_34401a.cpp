#include "calbench/simulator/meter_34401a.hpp"

#include <spdlog/spdlog.h>
#include <algorithm>
#include <array>
#include <cctype>
#include <cmath>
#include <cstdio>
#include <map>

namespace calbench::simulator {
namespace {

// The 34401A's texts for the codes the simulator raises (User's Guide, chapter 5).
const std::map<int, const char*>& error_texts() {
  static const std::map<int, const char*> texts{
      {0, "No error"},
      {-102, "Syntax error"},
      {-104, "Data type error"},
      {-108, "Parameter not allowed"},
      {-109, "Missing parameter"},
      {-113, "Undefined header"},
      {-151, "Invalid string data"},
      {-211, "Trigger ignored"},
      {-213, "Init ignored"},
      {-214, "Trigger deadlock"},
      {-221, "Settings conflict"},
      {-222, "Data out of range"},
      {-224, "Illegal parameter value"},
      {-230, "Data stale"},
      {-350, "Too many errors"},
      {-410, "Query INTERRUPTED"},
      {-420, "Query UNTERMINATED"},
      {531, "Insufficient memory"},
      {532, "Cannot achieve requested resolution"},
      {550, "Command not allowed in local"},
  };
  return texts;
}

constexpr std::size_t error_queue_size = 20;
constexpr std::size_t memory_readings = 512;
constexpr std::array<double, 5> nplc_choices{0.02, 0.2, 1, 10, 100};
constexpr std::array<double, 5> range_choices_v{0.1, 1, 10, 100, 1000};
constexpr double overload_v = 9.9e37;

std::string upper(std::string_view s) {
  std::string u(s);
  for (char& c : u) c = static_cast<char>(std::toupper(static_cast<unsigned char>(c)));
  return u;
}

std::string trim(std::string_view s) {
  std::size_t a = 0, b = s.size();
  while (a < b && std::isspace(static_cast<unsigned char>(s[a]))) ++a;
  while (b > a && std::isspace(static_cast<unsigned char>(s[b - 1]))) --b;
  return std::string(s.substr(a, b - a));
}

// A header pattern such as "[SENSe:]VOLTage[:DC]:NPLCycles": long forms with the short form in
// capitals, optional nodes in brackets.
struct Node {
  std::string long_form;  // upper-cased
  std::string short_form;
  bool optional;
};

std::vector<Node> compile(std::string_view pattern) {
  std::vector<Node> nodes;
  bool in_brackets = false;
  std::string word;
  auto flush = [&] {
    if (word.empty()) return;
    Node n{upper(word), {}, in_brackets};
    for (char c : word)
      if (std::isupper(static_cast<unsigned char>(c)) ||
          std::isdigit(static_cast<unsigned char>(c)) || c == '*')
        n.short_form += c;
    nodes.push_back(std::move(n));
    word.clear();
  };
  for (char c : pattern) {
    if (c == '[' || c == ']' || c == ':') {
      flush();
      if (c == '[') in_brackets = true;
      if (c == ']') in_brackets = false;
    } else {
      word += c;
    }
  }
  flush();
  return nodes;
}

bool match_nodes(const std::vector<Node>& nodes, std::size_t ni, const std::vector<std::string>& t,
                 std::size_t ti) {
  if (ni == nodes.size()) return ti == t.size();
  const Node& n = nodes[ni];
  if (ti < t.size() && (t[ti] == n.short_form || t[ti] == n.long_form) &&
      match_nodes(nodes, ni + 1, t, ti + 1))
    return true;
  return n.optional && match_nodes(nodes, ni + 1, t, ti);
}

struct Param {
  std::string text;  // trimmed, as sent
  std::string word;  // upper-cased
};

std::vector<Param> split_params(std::string_view s) {
  std::vector<Param> out;
  const std::string t = trim(s);
  if (t.empty()) return out;
  std::string cur;
  char quote = 0;
  for (char c : t) {
    if (quote) {
      cur += c;
      if (c == quote) quote = 0;
    } else if (c == '\'' || c == '"') {
      quote = c;
      cur += c;
    } else if (c == ',') {
      out.push_back({trim(cur), upper(trim(cur))});
      cur.clear();
    } else {
      cur += c;
    }
  }
  out.push_back({trim(cur), upper(trim(cur))});
  return out;
}

std::optional<double> parse_number(const std::string& word) {
  std::string w = word;
  // A volt or second suffix is allowed on numeric parameters.
  for (const char* suffix : {"MV", "V", "MS", "S"}) {
    const std::string sx(suffix);
    if (w.size() > sx.size() && w.ends_with(sx) &&
        (std::isdigit(static_cast<unsigned char>(w[w.size() - sx.size() - 1])) ||
         w[w.size() - sx.size() - 1] == '.')) {
      const double scale = (sx == "MV" || sx == "MS") ? 1e-3 : 1.0;
      w.resize(w.size() - sx.size());
      char* end = nullptr;
      const double v = std::strtod(w.c_str(), &end);
      if (end == w.c_str() || *end != '\0' || !std::isfinite(v)) return std::nullopt;
      return v * scale;
    }
  }
  char* end = nullptr;
  const double v = std::strtod(w.c_str(), &end);
  if (w.empty() || end == w.c_str() || *end != '\0' || !std::isfinite(v)) return std::nullopt;
  return v;
}

std::string nr3(double v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%+.8E", v);
  return buf;
}

std::string nr1(long long v) {
  char buf[32];
  std::snprintf(buf, sizeof buf, "%+lld", v);
  return buf;
}

std::optional<bool> parse_bool(const std::string& w) {
  if (w == "ON" || w == "1") return true;
  if (w == "OFF" || w == "0") return false;
  return std::nullopt;
}

std::string garble(std::string_view reply) {
  // Deterministic junk of the reply's length: high-bit bytes and stray separators.
  std::string g;
  for (std::size_t i = 0; i < std::max<std::size_t>(reply.size(), 4); ++i)
    g += static_cast<char>(0x80 + (i * 37) % 0x7F);
  return g;
}

}  // namespace

Meter34401A::Meter34401A(std::string name, Options options, SampleProvider provider)
    : name_(std::move(name)), options_(std::move(options)), provider_(std::move(provider)) {
  remote_ = !options_.rs232;  // a LAN meter is remote; over RS-232 it powers up in local
  reset_settings();
}

std::string Meter34401A::format_reading(double value_v) { return nr3(value_v); }

void Meter34401A::reset_settings() {
  autorange_ = true;
  range_v_ = 10;
  nplc_ = 10;
  autozero_ = true;
  autozero_once_pending_ = false;
  trigger_source_ = TriggerSource::immediate;
  trigger_delay_auto_ = true;
  trigger_count_ = 1;
  sample_count_ = 1;
  calc_state_ = false;
  calc_function_ = "NULL";
  display_text_.clear();
  display_on_ = true;
  memory_.clear();
  memory_recorded_ = false;
  waiting_for_trigger_ = false;
  measuring_until_s_.reset();
  stat_count_ = 0;
}

double Meter34401A::reading_period_s() const {
  // Auto delay for DC volts: 1.5 ms at NPLC >= 1, 1.0 ms below.
  const double delay_s = trigger_delay_auto_ ? (nplc_ >= 1 ? 0.0015 : 0.001) : trigger_delay_s_;
  // The fastest rate is about 1000 readings/s whatever the aperture (instruments.md).
  const double aperture_s = std::max(integration_time_s(), 0.001);
  return delay_s + aperture_s * (autozero_ ? 2.0 : 1.0);
}

double Meter34401A::resolution_v() const {
  // Resolution in parts of full scale per NPLC (instruments.md).
  static constexpr std::array<double, 5> ppm{1e-4, 1e-5, 3e-6, 1e-6, 3e-7};
  std::size_t i = 0;
  while (i + 1 < nplc_choices.size() && nplc_choices[i] < nplc_) ++i;
  return ppm[i] * range_v_;
}

double Meter34401A::effective_range_v(double value_v) const {
  if (!autorange_) return range_v_;
  for (double r : range_choices_v)
    if (std::fabs(value_v) <= 1.2 * r) return r;
  return range_choices_v.back();
}

void Meter34401A::push_error(int code) {
  if (errors_.size() >= error_queue_size) {
    errors_.back() = {-350, error_texts().at(-350)};
    return;
  }
  const auto it = error_texts().find(code);
  errors_.push_back({code, it != error_texts().end() ? it->second : "Unknown error"});
  spdlog::debug("{}: error {} {}", name_, code, errors_.back().text);
}

std::optional<std::vector<double>> Meter34401A::measure(double start_s, double& end_s,
                                                        const ReplyShaping& shaping) {
  const std::size_t count =
      static_cast<std::size_t>(sample_count_) * static_cast<std::size_t>(trigger_count_);
  const double period_s = options_.time.real_s(reading_period_s());
  SampleRequest request{count, start_s + period_s, period_s, integration_time_s()};
  end_s = start_s + period_s * static_cast<double>(count);
  std::optional<SampleBatch> batch = provider_ ? provider_(request) : std::nullopt;
  if (!batch) return std::nullopt;
  std::vector<double> values;
  values.reserve(batch->values_v.size());
  for (double v : batch->values_v) {
    if (batch->recorded) {
      values.push_back(v);
      continue;
    }
    if (shaping.overload) {
      values.push_back(overload_v);
      continue;
    }
    const double range = effective_range_v(v);
    if (std::fabs(v) > 1.2 * range) {
      values.push_back(v < 0 ? -overload_v : overload_v);
      continue;
    }
    const double saved = range_v_;
    range_v_ = range;
    const double step = resolution_v();
    range_v_ = saved;
    values.push_back(std::round(v / step) * step);
  }
  if (autozero_once_pending_) autozero_once_pending_ = false;
  accumulate_stats(values);
  return values;
}

void Meter34401A::accumulate_stats(const std::vector<double>& v) {
  if (!calc_state_ || calc_function_ != "AVER") return;
  for (double x : v) {
    if (std::fabs(x) >= overload_v) continue;
    if (stat_count_ == 0) stat_min_ = stat_max_ = x;
    stat_min_ = std::min(stat_min_, x);
    stat_max_ = std::max(stat_max_, x);
    stat_sum_ = (stat_count_ == 0 ? 0 : stat_sum_) + x;
    ++stat_count_;
  }
}

std::string Meter34401A::readings_text(const std::vector<double>& v) const {
  std::string s;
  for (std::size_t i = 0; i < v.size(); ++i) {
    if (i) s += ',';
    s += nr3(v[i]);
  }
  return s;
}

void Meter34401A::receive(std::string_view bytes, double now_s, const ReplyShaping& shaping) {
  for (char c : bytes) {
    if (c == 0x03) {
      device_clear();
      continue;
    }
    if (c == '\n') {
      std::string line;
      line.swap(input_);
      if (!line.empty() && line.back() == '\r') line.pop_back();
      execute_line(line, now_s, shaping);
      continue;
    }
    input_ += c;
  }
}

void Meter34401A::device_clear() {
  input_.clear();
  output_.clear();
  waiting_for_trigger_ = false;
  if (measuring_until_s_) {
    measuring_until_s_.reset();
    memory_.clear();
  }
}

void Meter34401A::link_reset() {
  // A driver recovers a TCP meter by reconnecting: that is its device clear.
  device_clear();
}

std::string Meter34401A::take_output(double now_s) {
  std::string out;
  while (!output_.empty() && output_.front().ready_s <= now_s) {
    out += output_.front().bytes;
    output_.pop_front();
  }
  return out;
}

std::optional<double> Meter34401A::next_output_s() const {
  if (output_.empty()) return std::nullopt;
  return output_.front().ready_s;
}

void Meter34401A::execute_line(std::string_view line, double now_s, const ReplyShaping& shaping) {
  // A new message while a reply is still being produced interrupts that query.
  if (!output_.empty() && output_.back().ready_s > now_s) {
    output_.clear();
    measuring_until_s_.reset();
    push_error(-410);
  }
  if (trim(line).empty()) return;
  header_path_.clear();  // each message starts at the root of the command tree
  // Split on ';' outside quotes.
  std::vector<std::string> commands;
  std::string cur;
  char quote = 0;
  for (char c : line) {
    if (quote) {
      if (c == quote) quote = 0;
    } else if (c == '\'' || c == '"') {
      quote = c;
    } else if (c == ';') {
      commands.push_back(cur);
      cur.clear();
      continue;
    }
    cur += c;
  }
  commands.push_back(cur);

  std::vector<std::string> replies;
  double ready_s = now_s;
  bool no_reply = false;
  for (const std::string& command : commands) {
    if (trim(command).empty()) continue;
    // A command error discards the rest of the message, as a SCPI parser does.
    if (!execute_command(command, now_s, replies, ready_s, no_reply, shaping)) break;
    if (no_reply) break;
  }
  if (no_reply || replies.empty()) return;
  std::string text;
  for (std::size_t i = 0; i < replies.size(); ++i) text += (i ? ";" : "") + replies[i];
  const std::string terminator = options_.rs232 ? "\r\n" : "\n";
  std::string bytes = text + terminator;
  if (shaping.mode == ReplyShaping::Mode::garbage)
    bytes = garble(text) + terminator;
  else if (shaping.mode == ReplyShaping::Mode::truncated)
    bytes = text.substr(0, text.size() / 2);  // no terminator: the reader times out
  output_.push_back({ready_s + shaping.extra_delay_s, std::move(bytes)});
}

// Executes one command of a message. Returns false after a command error (-1xx).
bool Meter34401A::execute_command(std::string_view command, double now_s,
                                  std::vector<std::string>& replies, double& ready_s,
                                  bool& no_reply, const ReplyShaping& shaping) {
  std::vector<std::string> matched;
  const bool ok = execute_header(command, now_s, replies, ready_s, no_reply, shaping, matched);
  // The path for the next relative header: this header without its last node.
  if (matched.size() > 1)
    header_path_.assign(matched.begin(), matched.end() - 1);
  else if (!matched.empty() && !matched[0].starts_with("*"))
    header_path_.clear();
  return ok;
}

bool Meter34401A::execute_header(std::string_view command, double now_s,
                                 std::vector<std::string>& replies, double& ready_s, bool& no_reply,
                                 const ReplyShaping& shaping,
                                 std::vector<std::string>& matched_out) {
  const std::string c = trim(command);
  const std::size_t space = c.find_first_of(" \t");
  std::string header = upper(space == std::string::npos ? c : c.substr(0, space));
  const std::vector<Param> params = split_params(
      space == std::string::npos ? std::string_view{} : std::string_view(c).substr(space));
  const bool query = !header.empty() && header.back() == '?';
  if (query) header.pop_back();
  const bool absolute = !header.empty() && header.front() == ':';
  if (absolute) header.erase(0, 1);
  std::vector<std::string> tokens;
  {
    std::string t;
    for (char ch : header) {
      if (ch == ':') {
        tokens.push_back(t);
        t.clear();
      } else {
        t += ch;
      }
    }
    tokens.push_back(t);
  }
  for (const std::string& t : tokens)
    if (t.empty()) {
      push_error(-113);
      return false;
    }
  // SCPI: a header without a leading ':' after a compound command is relative to that
  // command's path ("VOLT:RANG 10;NPLC 1"). Absolute headers are accepted too, leniently.
  std::vector<std::string> relative;
  if (!absolute && !header_path_.empty() && !tokens[0].starts_with("*")) {
    relative = header_path_;
    relative.insert(relative.end(), tokens.begin(), tokens.end());
  }
  std::vector<std::string> matched_tokens;
  struct Publish {
    std::vector<std::string>& from;
    std::vector<std::string>& to;
    ~Publish() { to = from; }
  } publish{matched_tokens, matched_out};
  auto is = [&](std::string_view pattern, bool want_query) {
    if (want_query != query) return false;
    // Patterns are literals: compile each once.
    static std::map<std::string_view, std::vector<Node>> compiled;
    auto it = compiled.find(pattern);
    if (it == compiled.end()) it = compiled.emplace(pattern, compile(pattern)).first;
    const std::vector<Node>& nodes = it->second;
    if (!relative.empty() && match_nodes(nodes, 0, relative, 0)) {
      matched_tokens = relative;
      return true;
    }
    if (match_nodes(nodes, 0, tokens, 0)) {
      matched_tokens = tokens;
      return true;
    }
    return false;
  };
  auto no_params = [&]() {
    if (params.empty()) return true;
    push_error(-108);
    return false;
  };
  auto one_param = [&]() -> const Param* {
    if (params.empty()) {
      push_error(-109);
      return nullptr;
    }
    if (params.size() > 1) {
      push_error(-108);
      return nullptr;
    }
    return &params[0];
  };
  auto measurement_allowed = [&]() {
    if (remote_ || !options_.rs232) return true;
    push_error(550);
    no_reply = true;
    return false;
  };
  // Sets range (and resolution) as CONFigure and MEASure do.
  auto configure = [&]() -> bool {
    if (params.size() > 2) {
      push_error(-108);
      return false;
    }
    bool auto_range = true;
    double range = range_v_;
    if (!params.empty()) {
      const std::string& w = params[0].word;
      if (w == "DEF" || w == "AUTO" || w == "DEFAULT") {
        auto_range = true;
      } else if (w == "MIN" || w == "MINIMUM") {
        auto_range = false;
        range = range_choices_v.front();
      } else if (w == "MAX" || w == "MAXIMUM") {
        auto_range = false;
        range = range_choices_v.back();
      } else if (const auto v = parse_number(w)) {
        auto_range = false;
        const auto it = std::find_if(range_choices_v.begin(), range_choices_v.end(),
                                     [&](double r) { return std::fabs(*v) <= r * (1 + 1e-9); });
        if (it == range_choices_v.end()) {
          push_error(-222);
          return true;
        }
        range = *it;
      } else {
        push_error(-224);
        return true;
      }
    }
    double nplc = 10;
    if (params.size() == 2) {
      const std::string& w = params[1].word;
      if (w != "DEF" && w != "DEFAULT" && auto_range) {
        push_error(-221);  // a resolution needs a fixed range
        return true;
      }
      if (w == "MIN" || w == "MINIMUM") {
        nplc = 100;
      } else if (w == "MAX" || w == "MAXIMUM") {
        nplc = 0.02;
      } else if (w != "DEF" && w != "DEFAULT") {
        const auto v = parse_number(w);
        if (!v || *v <= 0) {
          push_error(-224);
          return true;
        }
        static constexpr std::array<double, 5> ppm{1e-4, 1e-5, 3e-6, 1e-6, 3e-7};
        const double ratio = *v / range * (1 + 1e-9);
        std::size_t i = 0;
        while (i < ppm.size() && ppm[i] > ratio) ++i;
        if (i == ppm.size()) {
          push_error(532);
          return true;
        }
        nplc = nplc_choices[i];
      }
    }
    autorange_ = auto_range;
    range_v_ = range;
    nplc_ = nplc;
    trigger_source_ = TriggerSource::immediate;
    trigger_delay_auto_ = true;
    trigger_count_ = 1;
    sample_count_ = 1;
    calc_state_ = false;
    return true;
  };
  auto read_now = [&]() {
    if (!measurement_allowed()) return;
    if (trigger_source_ != TriggerSource::immediate) {
      push_error(-214);
      no_reply = true;
      return;
    }
    double end_s = 0;
    const double start_s = std::max(ready_s, now_s);
    const auto values = measure(start_s, end_s, shaping);
    if (!values) {
      spdlog::error("{}: no data for this measurement: no reply (the client will time out)", name_);
      no_reply = true;
      return;
    }
    ready_s = std::max(ready_s, end_s);
    replies.push_back(readings_text(*values));
  };

  if (tokens.size() == 1 && tokens[0].starts_with("*")) {
    const std::string& t = tokens[0];
    if (t == "*IDN" && query) {
      replies.push_back(options_.idn);
    } else if (t == "*RST" && !query) {
      reset_settings();
    } else if (t == "*CLS" && !query) {
      errors_.clear();
    } else if (t == "*OPC" && query) {
      replies.push_back("1");
    } else if ((t == "*OPC" || t == "*WAI" || t == "*ESE" || t == "*SRE") && !query) {
    } else if ((t == "*ESR" || t == "*STB" || t == "*ESE" || t == "*SRE" || t == "*TST") && query) {
      replies.push_back("+0");
    } else if (t == "*TRG" && !query) {
      if (waiting_for_trigger_) {
        waiting_for_trigger_ = false;
        double end_s = 0;
        const auto values = measure(now_s, end_s, init_shaping_);
        memory_ = values.value_or(std::vector<double>{});
        measuring_until_s_ = end_s;
      } else if (trigger_source_ == TriggerSource::bus) {
        push_error(-211);  // a trigger with no INIT waiting for it, as the 34401A reports
      }
    } else {
      push_error(-113);
      return false;
    }
    return true;
  }

  if (is("SYSTem:ERRor[:NEXT]", true)) {
    if (errors_.empty()) {
      replies.push_back("+0,\"No error\"");
    } else {
      replies.push_back(nr1(errors_.front().code) + ",\"" + errors_.front().text + "\"");
      errors_.pop_front();
    }
  } else if (is("SYSTem:REMote", false) || is("SYSTem:RWLock", false)) {
    remote_ = true;
  } else if (is("SYSTem:LOCal", false)) {
    remote_ = !options_.rs232;
  } else if (is("SYSTem:VERSion", true)) {
    replies.push_back("1991.0");
  } else if (is("SYSTem:BEEPer[:IMMediate]", false)) {
  } else if (is("CONFigure:VOLTage[:DC]", false)) {
    return configure();
  } else if (is("CONFigure", true)) {
    replies.push_back("\"VOLT " + nr3(range_v_) + "," + nr3(resolution_v()) + "\"");
  } else if (is("MEASure:VOLTage[:DC]", true)) {
    if (!measurement_allowed()) return true;
    if (!configure()) return false;
    read_now();
  } else if (is("[SENSe:]FUNCtion", false)) {
    const Param* p = one_param();
    if (!p) return false;
    const std::string w = p->word;
    if (w != "\"VOLT\"" && w != "\"VOLT:DC\"" && w != "'VOLT'" && w != "'VOLT:DC'" &&
        w != "\"VOLTAGE:DC\"" && w != "\"VOLTAGE\"") {
      spdlog::warn("{}: FUNC {} is not simulated (DC volts only)", name_, p->text);
      push_error(-224);
    }
  } else if (is("[SENSe:]FUNCtion", true)) {
    replies.push_back("\"VOLT\"");
  } else if (is("[SENSe:]VOLTage[:DC]:NPLCycles", false)) {
    const Param* p = one_param();
    if (!p) return false;
    std::optional<double> v;
    if (p->word == "MIN" || p->word == "MINIMUM") v = nplc_choices.front();
    if (p->word == "MAX" || p->word == "MAXIMUM") v = nplc_choices.back();
    if (!v) v = parse_number(p->word);
    if (!v) {
      push_error(-104);
      return true;
    }
    if (*v < nplc_choices.front() * (1 - 1e-9) || *v > nplc_choices.back() * (1 + 1e-9)) {
      push_error(-222);
      return true;
    }
    // The meter picks the next choice at or above the value asked for.
    nplc_ = *std::find_if(nplc_choices.begin(), nplc_choices.end(),
                          [&](double n) { return n >= *v * (1 - 1e-9); });
  } else if (is("[SENSe:]VOLTage[:DC]:NPLCycles", true)) {
    replies.push_back(nr3(nplc_));
  } else if (is("[SENSe:]VOLTage[:DC]:RANGe:AUTO", false)) {
    const Param* p = one_param();
    if (!p) return false;
    const auto b = parse_bool(p->word);
    if (!b)
      push_error(-224);
    else
      autorange_ = *b;
  } else if (is("[SENSe:]VOLTage[:DC]:RANGe:AUTO", true)) {
    replies.push_back(autorange_ ? "1" : "0");
  } else if (is("[SENSe:]VOLTage[:DC]:RANGe", false)) {
    const Param* p = one_param();
    if (!p) return false;
    std::optional<double> v;
    if (p->word == "MIN" || p->word == "MINIMUM") v = range_choices_v.front();
    if (p->word == "MAX" || p->word == "MAXIMUM") v = range_choices_v.back();
    if (!v) v = parse_number(p->word);
    if (!v) {
      push_error(-104);
      return true;
    }
    const auto it = std::find_if(range_choices_v.begin(), range_choices_v.end(),
                                 [&](double r) { return std::fabs(*v) <= r * (1 + 1e-9); });
    if (it == range_choices_v.end()) {
      push_error(-222);
      return true;
    }
    range_v_ = *it;
    autorange_ = false;
  } else if (is("[SENSe:]VOLTage[:DC]:RANGe", true)) {
    replies.push_back(nr3(range_v_));
  } else if (is("[SENSe:]VOLTage[:DC]:RESolution", true)) {
    replies.push_back(nr3(resolution_v()));
  } else if (is("[SENSe:]ZERO:AUTO", false)) {
    const Param* p = one_param();
    if (!p) return false;
    if (p->word == "ONCE") {
      autozero_ = false;
      autozero_once_pending_ = true;
    } else if (const auto b = parse_bool(p->word)) {
      autozero_ = *b;
    } else {
      push_error(-224);
    }
  } else if (is("[SENSe:]ZERO:AUTO", true)) {
    replies.push_back(autozero_ ? "1" : "0");
  } else if (is("TRIGger:SOURce", false)) {
    const Param* p = one_param();
    if (!p) return false;
    if (p->word == "IMM" || p->word == "IMMEDIATE")
      trigger_source_ = TriggerSource::immediate;
    else if (p->word == "BUS")
      trigger_source_ = TriggerSource::bus;
    else if (p->word == "EXT" || p->word == "EXTERNAL")
      trigger_source_ = TriggerSource::external;
    else
      push_error(-224);
  } else if (is("TRIGger:SOURce", true)) {
    replies.push_back(trigger_source_ == TriggerSource::immediate ? "IMM"
                      : trigger_source_ == TriggerSource::bus     ? "BUS"
                                                                  : "EXT");
  } else if (is("TRIGger:DELay:AUTO", false)) {
    const Param* p = one_param();
    if (!p) return false;
    const auto b = parse_bool(p->word);
    if (!b)
      push_error(-224);
    else
      trigger_delay_auto_ = *b;
  } else if (is("TRIGger:DELay:AUTO", true)) {
    replies.push_back(trigger_delay_auto_ ? "1" : "0");
  } else if (is("TRIGger:DELay", false)) {
    const Param* p = one_param();
    if (!p) return false;
    std::optional<double> v;
    if (p->word == "MIN" || p->word == "MINIMUM") v = 0;
    if (p->word == "MAX" || p->word == "MAXIMUM") v = 3600;
    if (!v) v = parse_number(p->word);
    if (!v)
      push_error(-104);
    else if (*v < 0 || *v > 3600)
      push_error(-222);
    else {
      trigger_delay_s_ = *v;
      trigger_delay_auto_ = false;
    }
  } else if (is("TRIGger:DELay", true)) {
    replies.push_back(nr3(trigger_delay_auto_ ? (nplc_ >= 1 ? 0.0015 : 0.001) : trigger_delay_s_));
  } else if (is("TRIGger:COUNt", false) || is("SAMPle:COUNt", false)) {
    const bool trigger = tokens[0].starts_with("TRIG");
    const Param* p = one_param();
    if (!p) return false;
    std::optional<double> v;
    if (p->word == "MIN" || p->word == "MINIMUM") v = 1;
    if (p->word == "MAX" || p->word == "MAXIMUM") v = 50000;
    if (!v) v = parse_number(p->word);
    if (!v)
      push_error(-104);
    else if (*v < 1 || *v > 50000 || std::floor(*v) != *v)
      push_error(-222);
    else
      (trigger ? trigger_count_ : sample_count_) = static_cast<int>(*v);
  } else if (is("TRIGger:COUNt", true)) {
    replies.push_back(nr1(trigger_count_));
  } else if (is("SAMPle:COUNt", true)) {
    replies.push_back(nr1(sample_count_));
  } else if (is("INITiate[:IMMediate]", false)) {
    if (!no_params() || !measurement_allowed()) return true;
    if (measuring_until_s_ && *measuring_until_s_ > now_s) {
      push_error(-213);
      return true;
    }
    if (static_cast<std::size_t>(sample_count_) * static_cast<std::size_t>(trigger_count_) >
        memory_readings) {
      push_error(531);
      return true;
    }
    memory_.clear();
    memory_recorded_ = false;
    if (trigger_source_ != TriggerSource::immediate) {
      waiting_for_trigger_ = true;
      init_shaping_ = shaping;
      return true;
    }
    double end_s = 0;
    const auto values = measure(now_s, end_s, shaping);
    if (!values) {
      spdlog::error("{}: no data for this measurement: FETC? will not be answered", name_);
      measuring_until_s_ = std::numeric_limits<double>::infinity();
      return true;
    }
    memory_ = *values;
    measuring_until_s_ = end_s;
  } else if (is("FETCh", true)) {
    if (!measurement_allowed()) return true;
    if (waiting_for_trigger_ || (measuring_until_s_ && std::isinf(*measuring_until_s_))) {
      no_reply = true;  // never triggered or no data: the client's read times out
      return true;
    }
    if (memory_.empty()) {
      push_error(-230);
      no_reply = true;
      return true;
    }
    if (measuring_until_s_) ready_s = std::max(ready_s, *measuring_until_s_);
    replies.push_back(readings_text(memory_));
  } else if (is("READ", true)) {
    read_now();
  } else if (is("DATA:POINts", true)) {
    const bool done = !measuring_until_s_ || *measuring_until_s_ <= now_s;
    replies.push_back(nr1(done ? static_cast<long long>(memory_.size()) : 0));
  } else if (is("CALCulate:FUNCtion", false)) {
    const Param* p = one_param();
    if (!p) return false;
    if (p->word == "AVER" || p->word == "AVERAGE")
      calc_function_ = "AVER";
    else if (p->word == "NULL")
      calc_function_ = "NULL";
    else
      push_error(-224);
  } else if (is("CALCulate:FUNCtion", true)) {
    replies.push_back(calc_function_);
  } else if (is("CALCulate:STATe", false)) {
    const Param* p = one_param();
    if (!p) return false;
    const auto b = parse_bool(p->word);
    if (!b)
      push_error(-224);
    else {
      calc_state_ = *b;
      if (*b) stat_count_ = 0;
    }
  } else if (is("CALCulate:STATe", true)) {
    replies.push_back(calc_state_ ? "1" : "0");
  } else if (is("CALCulate:AVERage:AVERage", true)) {
    replies.push_back(nr3(stat_count_ ? stat_sum_ / static_cast<double>(stat_count_) : 0));
  } else if (is("CALCulate:AVERage:MINimum", true)) {
    replies.push_back(nr3(stat_count_ ? stat_min_ : 0));
  } else if (is("CALCulate:AVERage:MAXimum", true)) {
    replies.push_back(nr3(stat_count_ ? stat_max_ : 0));
  } else if (is("CALCulate:AVERage:COUNt", true)) {
    replies.push_back(nr1(static_cast<long long>(stat_count_)));
  } else if (is("DISPlay:TEXT:CLEar", false)) {
    display_text_.clear();
  } else if (is("DISPlay:TEXT", false)) {
    const Param* p = one_param();
    if (!p) return false;
    const std::string& t = p->text;
    if (t.size() < 2 || (t.front() != '\'' && t.front() != '"') || t.back() != t.front()) {
      push_error(-151);
      return true;
    }
    display_text_ = t.substr(1, t.size() - 2).substr(0, 12);  // 12 characters fit
  } else if (is("DISPlay:TEXT", true)) {
    replies.push_back("\"" + display_text_ + "\"");
  } else if (is("DISPlay[:WINDow][:STATe]", false)) {
    const Param* p = one_param();
    if (!p) return false;
    const auto b = parse_bool(p->word);
    if (!b)
      push_error(-224);
    else
      display_on_ = *b;
  } else if (is("DISPlay[:WINDow][:STATe]", true)) {
    replies.push_back(display_on_ ? "1" : "0");
  } else {
    push_error(-113);
    return false;
  }
  return true;
}

}  // namespace calbench::simulator
