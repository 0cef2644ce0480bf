// The queue of runs waiting for the bench: kept in memory in order and on the disk (run.json
// state "queued"), so that a restarted daemon keeps it; the dispatcher thread starts the first
// queued run whenever the bench frees.
#include <algorithm>
#include <tuple>

#include "calbench/base/files.hpp"
#include "calbench/jsonio/parse.hpp"
#include "calbench/records/journal.hpp"
#include "event_bus.hpp"
#include "manager_detail.hpp"

namespace calbench::daemon {

namespace fs = std::filesystem;
using nlohmann::json;

namespace {

// A queued run that cannot start says why in its journal; its directory stays.
void journal_failure(const fs::path& dir, const std::string& why) {
  try {
    records::JournalWriter(dir / "journal.jsonl").append({records::End{"failed", why}, ""});
  } catch (const std::exception&) {
  }
}

// DATA_DIR/queue-order.json: {"queue": [id, ...]}, written when an operator reorders the
// queue. A restarted daemon queues the runs it names in that order, and after them the others
// in the order they were queued; a name that is no longer queued is passed over.
fs::path queue_order_path(const fs::path& data_dir) { return data_dir / "queue-order.json"; }

std::vector<std::string> read_queue_order(const fs::path& data_dir) {
  std::vector<std::string> ids;
  const std::optional<std::string> text = base::read_file(queue_order_path(data_dir));
  if (!text) return ids;
  try {
    const json doc = jsonio::parse(*text);
    for (const json& id : doc.at("queue"))
      if (id.is_string()) ids.push_back(id.get<std::string>());
  } catch (const std::exception&) {
    ids.clear();  // unreadable: the order in which the runs were queued
  }
  return ids;
}

// Whether the run's campaign never journaled a record: the daemon died after taking the run
// from the queue (or accepting it on a free bench), run.json saying "created", and before its
// journal held the run's start. Nothing was measured, and the run waits in the queue again.
bool never_began(const fs::path& dir, const records::RunInfo& info) {
  if (info.state != "queued" && info.state != "created") return false;
  try {
    records::JournalReader reader(dir / "journal.jsonl");
    return !reader.next();
  } catch (const std::exception&) {
    return false;  // a journal that cannot be read is listed as damaged, never rewritten
  }
}

}  // namespace

std::vector<std::string> Manager::queued() const {
  std::lock_guard lock(mutex_);
  std::vector<std::string> ids;
  for (const Queued& q : queue_) ids.push_back(q.id);
  return ids;
}

json Manager::queued_status_locked(std::size_t place) const {
  const Queued& q = queue_[place];
  return {{"id", q.id},
          {"name", q.prepared ? json(q.prepared->sequence.name) : json(nullptr)},
          {"state", "queued"},
          {"queue_position", place},
          {"queued", q.queued_at},
          {"progress", {{"done", 0}, {"total", q.total}}},
          {"current_step", nullptr},
          {"current_step_type", ""},
          {"eta_s", nullptr},
          {"last_error", nullptr}};
}

json Manager::queue_json_locked() const {
  json list = json::array();
  for (std::size_t k = 0; k < queue_.size(); ++k)
    list.push_back(
        {{"id", queue_[k].id},
         {"name", queue_[k].prepared ? json(queue_[k].prepared->sequence.name) : json(nullptr)},
         {"queue_position", k},
         {"queued", queue_[k].queued_at},
         {"total_positions", queue_[k].total}});
  return list;
}

void Manager::publish_queue_locked() { events_.publish("queue", {{"queue", queue_json_locked()}}); }

ApiResult Manager::remove_queued_locked(std::deque<Queued>::iterator queued) {
  const std::string id = queued->id;
  queue_.erase(queued);
  std::error_code ec;
  fs::remove_all(run_dir(id), ec);
  events_.publish(
      "state",
      {{"run", id}, {"state", "aborted"}, {"error", "removed from the queue before it started"}});
  publish_queue_locked();
  return {202, {{"id", id}, {"requested", "abort"}, {"removed", true}}};
}

ApiResult Manager::move_queued(const std::string& id, const std::string& body) {
  const json doc = jsonio::parse_or_discarded(body);
  const json* to =
      doc.is_object() && doc.contains("queue_position") ? &doc["queue_position"] : nullptr;
  std::lock_guard lock(mutex_);
  const auto it =
      std::find_if(queue_.begin(), queue_.end(), [&](const Queued& q) { return q.id == id; });
  if (it == queue_.end()) return {409, {{"error", "run " + id + " is not queued"}}};
  const std::size_t last = queue_.size() - 1;
  if (!to || !to->is_number_unsigned() || to->get<std::size_t>() > last)
    return {400,
            {{"error",
              "expected {\"queue_position\": N} with N from 0 (next) to " + std::to_string(last)},
             {"errors",
              {{{"source", "request body"},
                {"pointer", "/queue_position"},
                {"reason", "expected a whole number from 0 to " + std::to_string(last)}}}}}};
  const std::size_t place = to->get<std::size_t>();
  Queued moved = std::move(*it);
  queue_.erase(it);
  queue_.insert(queue_.begin() + static_cast<std::ptrdiff_t>(place), std::move(moved));
  json order = json::array();
  for (const Queued& q : queue_) order.push_back(q.id);
  try {
    base::write_file_atomically(queue_order_path(options_.data_dir),
                                json{{"queue", order}}.dump(2) + "\n");
  } catch (const std::exception& e) {
    // In memory the queue has its new order; a restart would not keep it: say so.
    publish_queue_locked();
    return {500,
            {{"error", std::string("the queue was reordered but its order could not be "
                                   "kept for a restart: ") +
                           e.what()}}};
  }
  publish_queue_locked();
  return {200, {{"id", id}, {"queue_position", place}, {"queue", queue_json_locked()}}};
}

void Manager::start_queued_locked(std::unique_lock<std::mutex>& lock) {
  // The probe uses the instruments from its own thread: the campaign waits until it is done.
  probe_done_.wait(lock, [&] { return !probing_; });
  if (closing_ || campaign_ || starting_ || queue_.empty()) return;
  Queued next = std::move(queue_.front());
  queue_.pop_front();
  publish_queue_locked();
  const fs::path dir = run_dir(next.id);
  try {
    records::RunInfo info = records::read_run_info(dir / "run.json");
    info.started = manager_detail::now_iso();
    info.state = "created";
    records::write_run_info(dir / "run.json", info);
    start_campaign_locked(next.id, std::move(*next.prepared), false);
  } catch (const std::exception& e) {
    const std::string why = std::string("the queued run could not be started: ") + e.what();
    journal_failure(dir, why);
    events_.publish("state", {{"run", next.id}, {"state", "failed"}, {"error", why}});
  }
  dispatch_.notify_all();
}

void Manager::dispatch() {
  for (;;) {
    std::shared_ptr<Campaign> c;
    {
      std::unique_lock lock(mutex_);
      dispatch_.wait(lock,
                     [&] { return closing_ || campaign_ || (!queue_.empty() && !starting_); });
      if (closing_) return;
      if (!campaign_) {
        start_queued_locked(lock);
        continue;
      }
      c = campaign_;
    }
    // Until that campaign's thread has ended (the run has parked and closed the instruments).
    join_campaign(c);
    std::lock_guard lock(mutex_);
    if (campaign_ == c) clear_campaign_locked();
  }
}

void Manager::reload_queue() {
  struct Found {
    std::string queued_at, id, sequence_text;
  };
  std::vector<Found> found;
  std::error_code ec;
  for (const auto& entry : fs::directory_iterator(options_.data_dir / "runs", ec)) {
    const fs::path dir = entry.path();
    if (!entry.is_directory(ec)) continue;
    records::RunInfo info;
    try {
      info = records::read_run_info(dir / "run.json");
    } catch (const std::exception&) {
      continue;  // listed as damaged, never started
    }
    if (!never_began(dir, info)) continue;
    if (info.state == "created") {
      // Back in the queue at the time it was first queued (or accepted): run.json first, then
      // the journal without a record, so that a kill in between finds a queued run again.
      try {
        if (!info.queued) info.queued = info.started;
        info.state = "queued";
        info.started.clear();
        records::write_run_info(dir / "run.json", info);
        requeued_at_start_.push_back(dir.filename().string());
      } catch (const std::exception&) {
        continue;  // listed as damaged
      }
    }
    fs::remove(dir / "journal.jsonl", ec);
    found.push_back(
        {info.queued.value_or(""), dir.filename().string(), info.sequence_text.value_or("")});
  }
  // The order an operator gave (queue-order.json) first, then the order of queueing.
  const std::vector<std::string> order = read_queue_order(options_.data_dir);
  const auto place = [&](const std::string& id) {
    return std::size_t(std::find(order.begin(), order.end(), id) - order.begin());
  };
  std::sort(found.begin(), found.end(), [&](const Found& a, const Found& b) {
    return std::make_tuple(place(a.id), a.queued_at, a.id) <
           std::make_tuple(place(b.id), b.queued_at, b.id);
  });
  for (const Found& f : found) {
    auto prepared = std::make_shared<Prepared>();
    try {
      if (f.sequence_text.empty()) throw std::runtime_error("run.json has no sequence_text");
      prepared->sequence = sequences::parse_sequence(f.sequence_text, f.id + "/run.json", bench_);
      prepared->plan = options_.planner(prepared->sequence, bench_);
    } catch (const std::exception& e) {
      journal_failure(run_dir(f.id),
                      std::string("the queued run no longer fits this bench: ") + e.what());
      continue;
    }
    const std::size_t total = prepared->plan.positions.size();
    queue_.push_back({f.id, total, f.queued_at, std::move(prepared)});
  }
}

}  // namespace calbench::daemon
