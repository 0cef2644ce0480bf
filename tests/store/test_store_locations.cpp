// What each backend says about a location it cannot use: which part is wrong, why, and never a
// password; and what each backend sets on its database (SQLite's WAL mode).
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>

#include "calbench/store/record_store.hpp"
#include "store_backends.hpp"

namespace calbench::store {
namespace {

using testing::PostgresBackend;
using testing::SqliteBackend;

struct Failure {
  StoreError::Kind kind;
  std::string message;
};

Failure failure_of_opening(const std::string& location) {
  try {
    open_record_store(location);
  } catch (const StoreError& error) {
    return {error.kind(), error.what()};
  }
  ADD_FAILURE() << "opened " << location;
  return {StoreError::Kind::invalid, ""};
}

bool mentions(const std::string& message, const std::string& part) {
  return message.find(part) != std::string::npos;
}

std::filesystem::path sqlite_path(const std::string& location) {
  return location.substr(std::string("sqlite:").size());
}

TEST(SqliteLocation, a_bad_path_is_named_with_why) {
  const std::filesystem::path file = sqlite_path(SqliteBackend::fresh_location());
  const std::filesystem::path directory = file.parent_path();

  Failure failure = failure_of_opening("");
  EXPECT_EQ(failure.kind, StoreError::Kind::bad_location);
  EXPECT_TRUE(mentions(failure.message, "empty")) << failure.message;

  failure = failure_of_opening("sqlite:");
  EXPECT_EQ(failure.kind, StoreError::Kind::bad_location);

  failure = failure_of_opening((directory / "missing" / "records.sqlite").string());
  EXPECT_EQ(failure.kind, StoreError::Kind::bad_location);
  EXPECT_TRUE(mentions(failure.message, (directory / "missing").string())) << failure.message;
  EXPECT_TRUE(mentions(failure.message, "does not exist")) << failure.message;

  failure = failure_of_opening("sqlite:" + directory.string());
  EXPECT_EQ(failure.kind, StoreError::Kind::bad_location);
  EXPECT_TRUE(mentions(failure.message, "is a directory")) << failure.message;

  std::ofstream(file) << "these are not the records you are looking for, padded to a page\n";
  failure = failure_of_opening(file.string());
  EXPECT_EQ(failure.kind, StoreError::Kind::bad_location);
  EXPECT_TRUE(mentions(failure.message, "not an SQLite database")) << failure.message;
  EXPECT_TRUE(mentions(failure.message, file.string())) << failure.message;
}

TEST(SqliteLocation, an_unknown_scheme_is_refused_without_its_password) {
  const Failure failure = failure_of_opening("mysql://lab:hunter2-secret@db.lab/records");
  EXPECT_EQ(failure.kind, StoreError::Kind::bad_location);
  EXPECT_TRUE(mentions(failure.message, "'mysql'")) << failure.message;
  EXPECT_FALSE(mentions(failure.message, "hunter2")) << failure.message;
}

TEST(SqliteLocation, the_database_is_in_wal_mode_and_a_plain_path_works) {
  const std::string location = SqliteBackend::fresh_location();
  const auto store = open_record_store(sqlite_path(location).string());  // without "sqlite:"
  EXPECT_EQ(store->location(), location);
  EXPECT_EQ(testing::query_text(location, "PRAGMA journal_mode"), "wal");
  store->add_dut(Dut{"SN-1", "", "", "", "", "", ""});
  EXPECT_TRUE(open_record_store(location)->dut("SN-1").has_value());
}

TEST(PostgresLocation, a_malformed_uri_is_named_without_its_password) {
  PostgresBackend::cluster();  // the binaries are there (else this fails)
  Failure failure = failure_of_opening("postgresql://bench:s3cr3t-pass@[::1/records");
  EXPECT_EQ(failure.kind, StoreError::Kind::bad_location);
  EXPECT_TRUE(mentions(failure.message, "PostgreSQL")) << failure.message;
  EXPECT_FALSE(mentions(failure.message, "s3cr3t-pass")) << failure.message;

  failure = failure_of_opening("postgresql:host=/tmp password=s3cr3t-pass nonsense");
  EXPECT_EQ(failure.kind, StoreError::Kind::bad_location);
  EXPECT_FALSE(mentions(failure.message, "s3cr3t-pass")) << failure.message;

  failure = failure_of_opening("postgresql:");
  EXPECT_EQ(failure.kind, StoreError::Kind::bad_location);
}

TEST(PostgresLocation, a_server_that_does_not_answer_is_unreachable) {
  const auto& cluster = PostgresBackend::cluster();
  const Failure failure = failure_of_opening(
      "postgresql://bench:s3cr3t-pass@/records?host=" + (cluster.directory() / "nothing").string() +
      "&port=1");
  EXPECT_EQ(failure.kind, StoreError::Kind::unreachable);
  EXPECT_TRUE(mentions(failure.message, "cannot connect")) << failure.message;
  EXPECT_FALSE(mentions(failure.message, "s3cr3t-pass")) << failure.message;
}

TEST(PostgresLocation, a_wrong_password_is_refused_without_the_password) {
  auto& cluster = PostgresBackend::cluster();
  cluster.execute("CREATE ROLE bench_user LOGIN PASSWORD 'right-pass-17'");
  cluster.execute("CREATE DATABASE lab_records OWNER bench_user");
  const std::string where = "@/lab_records?host=" + cluster.directory().string() +
                            "&port=" + std::to_string(cluster.port());

  const Failure failure = failure_of_opening("postgresql://bench_user:wrong-pass-42" + where);
  EXPECT_EQ(failure.kind, StoreError::Kind::refused);
  EXPECT_TRUE(mentions(failure.message, "password authentication failed")) << failure.message;
  EXPECT_FALSE(mentions(failure.message, "wrong-pass-42")) << failure.message;

  const Failure unknown_database =
      failure_of_opening("postgresql:" + cluster.conninfo("no_such_db"));
  EXPECT_EQ(unknown_database.kind, StoreError::Kind::bad_location);
  EXPECT_TRUE(mentions(unknown_database.message, "no_such_db")) << unknown_database.message;

  const auto store = open_record_store("postgresql://bench_user:right-pass-17" + where);
  EXPECT_FALSE(mentions(store->location(), "right-pass-17")) << store->location();
  EXPECT_TRUE(mentions(store->location(), "lab_records")) << store->location();
  store->add_dut(Dut{"SN-1", "", "", "", "", "", ""});
  EXPECT_TRUE(store->dut("SN-1").has_value());
}

TEST(PostgresLocation, a_server_restarted_between_calls_is_reconnected) {
  auto& cluster = PostgresBackend::cluster();
  const std::string location = PostgresBackend::fresh_location();
  const auto store = open_record_store(location);
  store->add_dut(Dut{"SN-1", "", "", "", "", "", ""});
  cluster.stop();
  try {
    store->dut("SN-1");
    ADD_FAILURE() << "a stopped server answered";
  } catch (const StoreError& error) {
    EXPECT_EQ(error.kind(), StoreError::Kind::unreachable) << error.what();
  }
  cluster.start();
  EXPECT_TRUE(store->dut("SN-1").has_value());
}

}  // namespace
}  // namespace calbench::store
