#include "event_bus.hpp"

#include <thread>

#include "calbench/jsonio/parse.hpp"

namespace calbench::daemon {

void EventBus::publish(records::EventBody event) {
  // The JSON is made outside the lock: a big calibration must not hold up the streams.
  std::string type(records::name_of(event));
  publish(std::move(type), records::to_json(std::move(event)));
}

std::vector<std::string_view> Event::pieces() const {
  const std::string_view rest = text ? std::string_view(*text) : std::string_view("null");
  if (!calibration) return {rest};
  // rest is the other members' object, "{...}" or "{}".
  const std::string_view members = rest.size() > 2 ? rest.substr(1) : std::string_view("}");
  return {"{\"calibration\":", *calibration, members.size() > 1 ? "," : "", members};
}

std::string Event::joined() const {
  std::string out;
  std::size_t size = 0;
  for (const std::string_view p : pieces()) size += p.size();
  out.reserve(size);
  for (const std::string_view p : pieces()) out += p;
  return out;
}

nlohmann::json Event::data() const {
  if (!text) return nlohmann::json();
  return nlohmann::json::parse(calibration ? joined() : *text, nullptr, false);
}

nlohmann::json Event::summary(
    std::span<const std::vector<std::string_view>> calibration_members) const {
  if (!text) return nlohmann::json();
  nlohmann::json data = jsonio::parse_or_discarded(*text);
  if (!calibration || !data.is_object()) return data;
  try {
    data["calibration"] = jsonio::parse_members(*calibration, calibration_members);
  } catch (const jsonio::JsonInputError&) {
    data["calibration"] = nlohmann::json(nlohmann::json::value_t::discarded);
  }
  return data;
}

void EventBus::publish(std::string type, nlohmann::json data) {
  auto text = std::make_shared<const std::string>(
      data.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace));
  data = nullptr;  // freed before the lock is taken
  push(Event{0, std::move(type), std::move(text), nullptr});
}

void EventBus::publish_calibration(std::string run, std::size_t step,
                                   std::shared_ptr<const std::string> calibration_text) {
  if (!calibration_text || calibration_text->empty() || *calibration_text == "null")
    return publish(records::CalibrationEvent{std::move(run), step, nullptr});
  // The event's other members, as records::to_json makes them without the calibration.
  nlohmann::json members = records::to_json(
      records::EventBody(records::CalibrationEvent{std::move(run), step, nullptr}));
  members.erase("calibration");
  push(Event{0, "calibration",
             std::make_shared<const std::string>(
                 members.dump(-1, ' ', false, nlohmann::json::error_handler_t::replace)),
             std::move(calibration_text)});
}

void EventBus::push(Event event) {
  {
    std::lock_guard lock(mutex_);
    event.id = next_id_++;
    events_.push_back(std::move(event));
    while (events_.size() > window_) events_.pop_front();
  }
  changed_.notify_all();
}

std::vector<Event> EventBus::wait_after(std::uint64_t after_id, std::chrono::milliseconds timeout) {
  std::unique_lock lock(mutex_);
  changed_.wait_for(lock, timeout,
                    [&] { return closed_ || (!events_.empty() && events_.back().id > after_id); });
  return after_locked(after_id);
}

std::vector<Event> EventBus::wait_after(std::uint64_t after_id, std::stop_token stop) {
  std::unique_lock lock(mutex_);
  changed_.wait(lock, stop,
                [&] { return closed_ || (!events_.empty() && events_.back().id > after_id); });
  return after_locked(after_id);
}

std::vector<Event> EventBus::after_locked(std::uint64_t after_id) const {
  std::vector<Event> out;
  for (const Event& e : events_)
    if (e.id > after_id) out.push_back(e);
  return out;
}

bool EventBus::closed() const {
  std::lock_guard lock(mutex_);
  return closed_;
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

std::vector<Event> EventBatches::wait_after(std::uint64_t after_id,
                                            std::chrono::milliseconds timeout, bool gather) {
  if (took_events_ && gather) std::this_thread::sleep_for(gather_time);
  std::vector<Event> batch = bus_.wait_after(after_id, timeout);
  took_events_ = !batch.empty();
  return batch;
}

std::vector<Event> EventBatches::wait_after(std::uint64_t after_id, std::stop_token stop,
                                            bool gather) {
  if (took_events_ && gather) std::this_thread::sleep_for(gather_time);
  std::vector<Event> batch = bus_.wait_after(after_id, std::move(stop));
  took_events_ = !batch.empty();
  return batch;
}

}  // namespace calbench::daemon
