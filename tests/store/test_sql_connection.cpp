// The connection layer's transactions: run again when they lost a race, given up (with the
// location, as unreachable) when they keep losing, rolled back on any other failure; and a
// real SQLite writer waiting for another connection's transaction rather than failing.
#include <gtest/gtest.h>

#include <chrono>
#include <thread>

#include "calbench/store/record_store.hpp"
#include "connections.hpp"
#include "store_backends.hpp"

namespace calbench::store {
namespace {

// A connection that loses the race `losses` times at commit, then commits.
class RacingConnection final : public sql::Connection {
 public:
  explicit RacingConnection(int losses) : losses_(losses) {}
  std::string location() const override { return "sqlite:/racing"; }
  void begin(sql::Access) override { ++begun; }
  void commit() override {
    if (losses_-- > 0) throw sql::RetryTransaction("database is locked");
    ++committed;
  }
  void rollback() noexcept override { ++rolled_back; }
  std::int64_t exec(std::string_view, const sql::Params& = {}) override { return 0; }
  void each_row(std::string_view, const sql::Params&, const sql::RowHandler&) override {}

  int begun = 0, committed = 0, rolled_back = 0;

 private:
  int losses_;
};

TEST(SqlTransaction, a_lost_race_runs_the_whole_transaction_again) {
  RacingConnection connection(3);
  int runs = 0;
  EXPECT_EQ(sql::in_transaction(connection, sql::Access::write, [&] { return ++runs; }), 4);
  EXPECT_EQ(connection.begun, 4);
  EXPECT_EQ(connection.rolled_back, 3);
  EXPECT_EQ(connection.committed, 1);
}

TEST(SqlTransaction, a_race_lost_again_and_again_is_given_up_as_unreachable) {
  RacingConnection connection(1000);
  try {
    sql::in_transaction(connection, sql::Access::write, [] {});
    ADD_FAILURE() << "no error";
  } catch (const StoreError& error) {
    EXPECT_EQ(error.kind(), StoreError::Kind::unreachable);
    EXPECT_NE(std::string(error.what()).find("sqlite:/racing"), std::string::npos) << error.what();
    EXPECT_NE(std::string(error.what()).find("database is locked"), std::string::npos);
  }
  EXPECT_EQ(connection.committed, 0);
  EXPECT_EQ(connection.rolled_back, connection.begun);
}

TEST(SqlTransaction, any_other_failure_rolls_back_and_goes_through) {
  RacingConnection connection(0);
  EXPECT_THROW(sql::in_transaction(connection, sql::Access::write,
                                   [] { throw StoreError(StoreError::Kind::invalid, "no"); }),
               StoreError);
  EXPECT_EQ(connection.begun, 1);
  EXPECT_EQ(connection.rolled_back, 1);
  EXPECT_EQ(connection.committed, 0);
}

TEST(SqliteLocation, a_writer_waits_for_another_connections_transaction) {
  const std::string location = testing::SqliteBackend::fresh_location();
  const auto store = open_record_store(location);
  const auto other = open_sql_connection(location);
  other->begin(sql::Access::write);
  other->exec(
      "INSERT INTO duts (serial, manufacturer, model, owner, customer, notes, "
      "registered_utc) VALUES ('SN-0', '', '', '', '', '', '')");
  std::thread holder([&] {
    std::this_thread::sleep_for(std::chrono::milliseconds(300));
    other->commit();
  });
  const auto start = std::chrono::steady_clock::now();
  store->add_dut(Dut{"SN-1", "", "", "", "", "", ""});
  const auto waited = std::chrono::steady_clock::now() - start;
  holder.join();
  EXPECT_GE(waited, std::chrono::milliseconds(250));
  EXPECT_EQ(store->duts().size(), 2u);
}

}  // namespace
}  // namespace calbench::store
