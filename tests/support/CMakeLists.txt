# Test fixtures shared by several test folders.
# calbench_test_postgres: a private PostgreSQL 15 cluster per test process (postgres_cluster.hpp)
# for the store's tests and the daemon's integration tests with a lab database.
find_package(PkgConfig REQUIRED)
pkg_check_modules(LIBPQ REQUIRED IMPORTED_TARGET libpq)
add_library(calbench_test_postgres STATIC postgres_cluster.cpp)
target_include_directories(calbench_test_postgres PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(calbench_test_postgres PUBLIC PkgConfig::LIBPQ PRIVATE calbench_warnings)
