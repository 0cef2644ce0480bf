# calbench_store: the lab's record store (include/calbench/store/record_store.hpp): DUTs,
# reference equipment, runs with their calibrated values, and numbered certificates. One store
# logic (src/sql_record_store.cpp, src/schema.cpp) in portable SQL over a small connection
# abstraction (src/sql_connection.hpp) with two implementations: SQLite in WAL mode for one
# bench (the default) and PostgreSQL over libpq for a lab of benches. Below the daemon; needs
# only base (times as text) and nlohmann-json.
find_package(SQLite3 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBPQ REQUIRED IMPORTED_TARGET libpq)

add_library(calbench_store STATIC
  src/location.cpp
  src/sql_connection.cpp
  src/sqlite_connection.cpp
  src/postgres_connection.cpp
  src/schema.cpp
  src/stored_content.cpp
  src/sql_record_store.cpp
  src/open_record_store.cpp)
target_include_directories(calbench_store PUBLIC include)
target_link_libraries(calbench_store PUBLIC nlohmann_json::nlohmann_json
                      PRIVATE calbench_base SQLite::SQLite3 PkgConfig::LIBPQ Threads::Threads
                      calbench_warnings)
