// A fake Modbus rotary stage for the driver tests, built on libmodbus's server side and on
// the same register-map profile the driver uses: many units on one TCP port (dispatch by unit
// id) or one unit on the master side of a pseudo-terminal (RTU). Motion is linear at the
// commanded speed; a move while not homed raises alarm 3 (profiles with a homed bit); writes
// to read-only or unmapped registers answer exception 2. Faults: stall (never in position),
// a miss (the next move stops off target), an exception on the next write, drop the TCP
// connection after N requests, stop listening.
#pragma once

#include <modbus.h>

#include <chrono>
#include <map>
#include <mutex>
#include <string>
#include <thread>
#include <vector>

#include "calbench/instruments/register_map.hpp"

namespace calbench::test {

class FakeStage {
 public:
  enum class Link { tcp, rtu };
  FakeStage(Link link, instruments::RegisterMapProfile profile, std::vector<int> units = {1});
  ~FakeStage();
  FakeStage(const FakeStage&) = delete;
  FakeStage& operator=(const FakeStage&) = delete;

  std::string uri(int unit) const;

  void set_stall(int unit, bool stall);
  void set_miss_counts(int unit, std::int64_t counts, int moves);  // next moves end off target
  void set_exception_on_next_write(int code);
  void drop_connection_after(int requests);  // closes the client's socket (TCP)
  void set_silent_requests(int count);       // the next count requests get no answer
  void set_homed(int unit, bool homed);
  void raise_alarm(int unit, std::int64_t code);
  void stop_listening();  // closes the listening socket and every connection

  std::int64_t position_counts(int unit);
  std::int64_t alarm_code(int unit);
  int requests() const;
  int writes() const;
  int accepted() const;

 private:
  struct Axis {
    modbus_mapping_t* map = nullptr;
    double pos = 0, start = 0, target = 0, speed = 1;
    std::chrono::steady_clock::time_point t0{};
    bool moving = false, homing = false, homed = false, stall = false;
    std::int64_t alarm = 0;
    std::int64_t miss = 0;
    int miss_moves = 0;
    std::uint32_t last_command = 0;
  };
  void run();
  void handle(modbus_t* ctx, const std::uint8_t* query, int length);
  void update(Axis& a);
  void publish(Axis& a);
  void after_write(Axis& a);
  void start_motion(Axis& a, double target, double speed);
  std::int64_t get(const Axis& a, instruments::StageField f) const;
  void put(Axis& a, instruments::StageField f, std::int64_t v);

  Link link_;
  instruments::RegisterMapProfile profile_;
  modbus_t* ctx_ = nullptr;
  int listen_fd_ = -1;
  int port_ = 0;
  int master_fd_ = -1, slave_fd_ = -1;
  std::string slave_path_;
  int wake_[2] = {-1, -1};
  std::thread thread_;

  mutable std::mutex mutex_;
  std::map<int, Axis> axes_;
  int requests_ = 0, writes_ = 0, accepted_ = 0;
  int exception_next_write_ = 0;
  int drop_after_ = -1;
  int silent_ = 0;
  bool stop_listening_ = false;
};

}  // namespace calbench::test
