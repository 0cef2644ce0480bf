#include "store_sink.hpp"

#include <spdlog/spdlog.h>

#include <algorithm>
#include <cctype>
#include <regex>
#include <system_error>

#include "calbench/base/percent_escapes.hpp"
#include "calbench/base/time_text.hpp"
#include "sink_thread.hpp"
#include "stored_run.hpp"

namespace calbench::daemon {

namespace fs = std::filesystem;

namespace {

std::string runs_text(std::size_t n) { return std::to_string(n) + (n == 1 ? " run" : " runs"); }

}  // namespace

RunStoreWriter::RunStoreWriter(std::string shown, Open open, std::string bench_id, Log log,
                               StoreWriterOptions options)
    : shown_(std::move(shown)),
      open_(std::move(open)),
      bench_id_(std::move(bench_id)),
      log_(std::move(log)),
      options_(options) {
  try {
    store_ = open_();
    counts_.connected = true;
  } catch (const store::StoreError& e) {
    if (e.kind() == store::StoreError::Kind::bad_location ||
        e.kind() == store::StoreError::Kind::schema)
      throw;
    std::unique_lock lock(mutex_);
    note_unreachable_locked(e.what());
  }
  thread_ = start_sink_thread("calbench-store", [this] { run(); });
}

RunStoreWriter::~RunStoreWriter() {
  stop_sink_thread(thread_, mutex_, changed_, [this] {
    stopping_ = true;
    drain_until_ = std::chrono::steady_clock::now() +
                   std::chrono::duration_cast<std::chrono::steady_clock::duration>(
                       std::chrono::duration<double>(options_.drain_s));
  });
  if (!queue_.empty())
    log_(LogLevel::warning, "record store " + shown_ + ": " + runs_text(queue_.size()) +
                                " not recorded (calbenchd stops); the next start records them");
}

void RunStoreWriter::record(const fs::path& run_dir) noexcept {
  try {
    {
      std::lock_guard lock(mutex_);
      // The one in hand was read before this change: it is queued again.
      const auto waiting = queue_.begin() + (in_hand_ ? 1 : 0);
      if (std::find(waiting, queue_.end(), run_dir) != queue_.end()) return;
      queue_.push_back(run_dir);
      counts_.pending = queue_.size();
    }
    changed_.notify_all();
  } catch (const std::exception&) {
    // No memory for the queue: the next start's reconcile records the run.
  }
}

void RunStoreWriter::reconcile(const fs::path& runs_dir) {
  {
    std::lock_guard lock(mutex_);
    reconcile_dir_ = runs_dir;
  }
  changed_.notify_all();
}

void RunStoreWriter::scan_locked(std::unique_lock<std::mutex>& lock) {
  const fs::path runs_dir = std::move(*reconcile_dir_);
  reconcile_dir_.reset();
  scanning_ = true;
  lock.unlock();
  std::vector<fs::path> dirs;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(runs_dir, ec))
    if (entry.is_directory(ec) && recordable_run_directory(entry.path()))
      dirs.push_back(entry.path());
  // Oldest first: run ids sort as the runs were submitted.
  std::sort(dirs.begin(), dirs.end());
  for (const fs::path& dir : dirs) record(dir);
  lock.lock();
  scanning_ = false;
  changed_.notify_all();
}

std::shared_ptr<store::RecordStore> RunStoreWriter::store() const {
  std::lock_guard lock(mutex_);
  return store_;
}

StoreWriterCounts RunStoreWriter::counts() const {
  std::lock_guard lock(mutex_);
  return counts_;
}

bool RunStoreWriter::wait_caught_up(std::chrono::duration<double> timeout) const {
  std::unique_lock lock(mutex_);
  return changed_.wait_for(lock, timeout,
                           [&] { return queue_.empty() && !reconcile_dir_ && !scanning_; });
}

void RunStoreWriter::note_unreachable_locked(const std::string& why) {
  counts_.connected = false;
  if (away_logged_) return;
  away_logged_ = true;
  log_(LogLevel::warning, "record store " + shown_ + " cannot be used: " + why +
                              "; runs go on, and are recorded when it answers again");
}

bool RunStoreWriter::open_locked(std::unique_lock<std::mutex>& lock) {
  lock.unlock();
  std::shared_ptr<store::RecordStore> opened;
  std::string why;
  try {
    opened = open_();
  } catch (const std::exception& e) {
    why = e.what();
  }
  lock.lock();
  if (!opened) {
    note_unreachable_locked(why);
    return false;
  }
  store_ = std::move(opened);
  counts_.connected = true;
  if (away_logged_)
    log_(LogLevel::info,
         "record store " + shown_ + " answers again: " + runs_text(queue_.size()) + " to record");
  away_logged_ = false;
  return true;
}

bool RunStoreWriter::record_one(const fs::path& dir, std::unique_lock<std::mutex>& lock) {
  const std::shared_ptr<store::RecordStore> s = store_;
  lock.unlock();
  enum class Outcome { recorded, unchanged, failed, away } outcome = Outcome::failed;
  std::string why;
  try {
    if (!recordable_run_directory(dir)) {
      outcome = Outcome::unchanged;  // gone (an aborted queued run), or not started yet
    } else {
      const store::StoredRun run = stored_run_from_directory(dir, bench_id_);
      outcome = s->record_run(run) ? Outcome::recorded : Outcome::unchanged;
    }
  } catch (const store::StoreError& e) {
    why = e.what();
    outcome = e.kind() == store::StoreError::Kind::unreachable ? Outcome::away : Outcome::failed;
  } catch (const std::exception& e) {
    why = e.what();
  }
  lock.lock();
  switch (outcome) {
    case Outcome::recorded:
      ++counts_.recorded;
      log_(LogLevel::debug,
           "record store " + shown_ + ": run " + dir.filename().string() + " recorded");
      return true;
    case Outcome::unchanged:
      ++counts_.unchanged;
      return true;
    case Outcome::failed:
      ++counts_.failed;
      log_(LogLevel::error,
           "record store " + shown_ + ": run " + dir.filename().string() + " not recorded: " + why);
      return true;
    case Outcome::away:
      // Opened afresh on the next attempt: a connection that broke is not used again.
      if (store_ == s) store_.reset();
      note_unreachable_locked(why);
      return false;
  }
  return true;
}

void RunStoreWriter::run() {
  std::unique_lock lock(mutex_);
  const auto back_off = [&] {
    backoff_s_ = backoff_s_ == 0 ? options_.first_backoff_s
                                 : std::min(backoff_s_ * 2, options_.max_backoff_s);
    changed_.wait_for(lock, std::chrono::duration<double>(backoff_s_), [&] { return stopping_; });
  };
  for (;;) {
    if (stopping_ &&
        (queue_.empty() || !store_ || std::chrono::steady_clock::now() >= drain_until_))
      return;
    if (!store_) {
      if (!open_locked(lock)) {
        back_off();
        continue;
      }
      backoff_s_ = 0;
    }
    if (reconcile_dir_) {
      scan_locked(lock);
      continue;
    }
    if (queue_.empty()) {
      changed_.wait(lock, [&] { return stopping_ || !queue_.empty() || reconcile_dir_; });
      continue;
    }
    const fs::path dir = queue_.front();
    in_hand_ = true;
    const bool answered = record_one(dir, lock);
    in_hand_ = false;
    if (!answered) {
      back_off();
      continue;
    }
    backoff_s_ = 0;
    queue_.pop_front();
    counts_.pending = queue_.size();
    changed_.notify_all();
  }
}

std::string store_location_for(std::string_view given, const fs::path& data_dir) {
  if (given.empty()) return (data_dir / "records.sqlite").string();
  const std::string text(given);
  // A URI or a PostgreSQL location is the store's to read (and to refuse).
  if (text.rfind("postgres", 0) == 0 || text.find("://") != std::string::npos) return text;
  const bool prefixed = text.rfind("sqlite:", 0) == 0;
  const fs::path path = prefixed ? fs::path(text.substr(7)) : fs::path(text);
  if (path.is_absolute()) return text;
  return (prefixed ? "sqlite:" : "") + (data_dir / path).string();
}

namespace {

// A URI's query with the value of each key that libpq reads as password or sslpassword masked:
// libpq percent-decodes a query's keys as it does its values ("pass%77ord=PW").
std::string query_secrets_masked(std::string uri) {
  if (uri.find("://") == std::string::npos) return uri;
  const auto query = uri.find('?');
  if (query == std::string::npos) return uri;
  std::string masked = uri.substr(0, query + 1);
  std::string_view rest = std::string_view(uri).substr(query + 1);
  bool first = true;
  while (true) {
    const auto amp = rest.find('&');
    const std::string_view pair = rest.substr(0, amp);
    const auto equals = pair.find('=');
    std::string key = percent_decoded(pair.substr(0, equals));
    std::transform(key.begin(), key.end(), key.begin(),
                   [](unsigned char c) { return static_cast<char>(std::tolower(c)); });
    if (!first) masked += '&';
    first = false;
    if (equals != std::string_view::npos && (key == "password" || key == "sslpassword"))
      masked += std::string(pair.substr(0, equals)) + "=...";
    else
      masked += pair;
    if (amp == std::string_view::npos) break;
    rest = rest.substr(amp + 1);
  }
  return masked;
}

}  // namespace

std::string store_location_shown(std::string_view location) {
  std::string shown = query_secrets_masked(std::string(location));
  // scheme://user:password@host -> scheme://user@host
  static const std::regex uri_password(R"(^([A-Za-z][A-Za-z0-9+.-]*://[^/@:?#]*):[^/@?#]*@)");
  shown = std::regex_replace(shown, uri_password, "$1@");
  // password=... in a key=value string or a URI's query
  static const std::regex key_password(R"((password\s*=\s*)('([^'\\]|\\.)*'|[^&\s]*))",
                                       std::regex::icase);
  return std::regex_replace(shown, key_password, "$1...");
}

std::shared_ptr<RunStoreWriter> open_store_writer(std::string_view given, const fs::path& data_dir,
                                                  std::string bench_id, double retry_max_s) {
  const std::string location = store_location_for(given, data_dir);
  StoreWriterOptions options;
  options.max_backoff_s = std::max(retry_max_s, options.first_backoff_s);
  return std::make_shared<RunStoreWriter>(
      store_location_shown(location), [location] { return store::open_record_store(location); },
      std::move(bench_id),
      [](LogLevel level, const std::string& line) {
        const auto logger = spdlog::default_logger();
        switch (level) {
          case LogLevel::debug:
            return logger->debug("{}", line);
          case LogLevel::info:
            return logger->info("{}", line);
          case LogLevel::warning:
            return logger->warn("{}", line);
          case LogLevel::error:
            return logger->error("{}", line);
        }
      },
      options);
}

}  // namespace calbench::daemon
