#include "event_bus.hpp"

namespace calbench::daemon {

void EventBus::publish(records::EventBody event) {
  // The JSON is made outside the lock: a big calibration must not hold up the streams.
  std::string type(records::event_type(event));
  publish(std::move(type), records::to_json(std::move(event)));
}

nlohmann::json Event::data() const {
  return text ? nlohmann::json::parse(*text, nullptr, false) : nlohmann::json();
}

void EventBus::publish(std::string type, nlohmann::json data) {
  auto text = std::make_shared<const std::string>(
      data.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
  data = nullptr;  // freed before the lock is taken
  {
    std::lock_guard lock(mutex_);
    events_.push_back({next_id_, std::move(type), std::move(text)});
    ++next_id_;
    while (events_.size() > window_) events_.pop_front();
  }
  changed_.notify_all();
}

std::vector<Event> EventBus::wait_after(std::uint64_t after_id, std::chrono::milliseconds timeout) {
  std::unique_lock lock(mutex_);
  changed_.wait_for(lock, timeout,
                    [&] { return closed_ || (!events_.empty() && events_.back().id > after_id); });
  std::vector<Event> out;
  for (const Event& e : events_)
    if (e.id > after_id) out.push_back(e);
  return out;
}

std::uint64_t EventBus::last_id() const {
  std::lock_guard lock(mutex_);
  return next_id_ - 1;
}

void EventBus::close() {
  {
    std::lock_guard lock(mutex_);
    closed_ = true;
  }
  changed_.notify_all();
}

}  // namespace calbench::daemon
