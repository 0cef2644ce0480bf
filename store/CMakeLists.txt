# calbench_store: the lab's record store (include/calbench/store/record_store.hpp): DUTs,
# reference equipment, runs with their calibrated values, and numbered certificates. One store
# logic (src/sql_record_store.cpp, src/schema.cpp) in portable SQL over a small connection
# abstraction (src/sql_connection.hpp) with two implementations: SQLite in WAL mode for one
# bench (the default) and PostgreSQL over libpq for a lab of benches. Below the daemon; needs
# only base (times as text) and nlohmann-json.
#
# The PostgreSQL backend is a module of its own, calbench_store_postgresql.so in lib/calbench
# beside bin/ (src/postgres_module.hpp), which calbench_store loads the first time a program
# opens a postgresql: location: no program links libpq, so none loads it (and the shared
# libraries it needs) at start-up unless it uses PostgreSQL.
find_package(SQLite3 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBPQ REQUIRED IMPORTED_TARGET libpq)

add_library(calbench_store STATIC
  src/location.cpp
  src/location_secrets.cpp
  src/sql_connection.cpp
  src/sqlite_connection.cpp
  src/postgres_module.cpp
  src/schema.cpp
  src/stored_content.cpp
  src/sql_record_store.cpp
  src/open_record_store.cpp)
target_include_directories(calbench_store PUBLIC include)
target_link_libraries(calbench_store PUBLIC nlohmann_json::nlohmann_json
                      PRIVATE calbench_base SQLite::SQLite3 Threads::Threads ${CMAKE_DL_LIBS}
                      calbench_warnings)
target_compile_definitions(calbench_store PRIVATE CALBENCH_VERSION="${CALBENCH_VERSION}"
                           CALBENCH_MODULE_DIR_FROM_BIN="${CALBENCH_MODULE_DIR_FROM_BIN}")

# The module: the backend with its own copy of the little of the store it uses (the connection
# abstraction, the locations' secrets), every symbol hidden but its two entry points.
add_library(calbench_store_postgresql MODULE
  src/postgres_connection.cpp
  src/sql_connection.cpp
  src/location_secrets.cpp)
target_include_directories(calbench_store_postgresql PRIVATE include)
target_link_libraries(calbench_store_postgresql PRIVATE nlohmann_json::nlohmann_json PkgConfig::LIBPQ
                      calbench_warnings)
target_compile_definitions(calbench_store_postgresql PRIVATE CALBENCH_VERSION="${CALBENCH_VERSION}")
set_target_properties(calbench_store_postgresql PROPERTIES
  PREFIX ""
  CXX_VISIBILITY_PRESET hidden
  VISIBILITY_INLINES_HIDDEN ON
  LIBRARY_OUTPUT_DIRECTORY ${CMAKE_RUNTIME_OUTPUT_DIRECTORY}/${CALBENCH_MODULE_DIR_FROM_BIN})
# Every symbol the module uses is in the libraries it links: nothing left to the program.
target_link_options(calbench_store_postgresql PRIVATE LINKER:-z,defs)
# Whatever links the store gets the module built beside it.
add_dependencies(calbench_store calbench_store_postgresql)
