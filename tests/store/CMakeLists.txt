# The record store (store/): one typed suite against both backends, SQLite and a private
# PostgreSQL 15 cluster (tests/support/postgres_cluster.hpp), and each backend's locations.
# Registered as two tests per binary (one per backend) rather than one per case: each test
# process starts its own cluster once.
add_library(calbench_store_test_backends STATIC store_backends.cpp)
target_include_directories(calbench_store_test_backends PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}
                           ${PROJECT_SOURCE_DIR}/store/src)
target_link_libraries(calbench_store_test_backends PUBLIC calbench_store calbench_test_postgres
                      PRIVATE calbench_warnings)

add_executable(store_worker store_worker.cpp)
target_link_libraries(store_worker PRIVATE calbench_store calbench_warnings)

add_executable(test_store test_record_store.cpp test_store_locations.cpp test_sql_connection.cpp)
target_link_libraries(test_store PRIVATE calbench_store_test_backends calbench_base
                      GTest::gtest_main Threads::Threads calbench_warnings)
target_compile_definitions(test_store PRIVATE CALBENCH_STORE_WORKER="$<TARGET_FILE:store_worker>")
add_dependencies(test_store store_worker)
add_test(NAME store.sqlite COMMAND test_store --gtest_filter=*Sqlite*:SqlTransaction.*)
add_test(NAME store.postgresql COMMAND test_store --gtest_filter=*Postgres*)
set_tests_properties(store.sqlite store.postgresql PROPERTIES TIMEOUT 120)

# 10,000 recorded calibrations on each backend: the history of one DUT, the list of DUTs,
# recording a run (`make bench` runs it; figures in docs/performance.md).
add_executable(bench_store bench_store.cpp)
target_link_libraries(bench_store PRIVATE calbench_store_test_backends Threads::Threads
                      calbench_warnings)

# The PostgreSQL backend as a module: the executables start without libpq, load it beside them
# for a postgresql: location, and name its path when it is missing or not the module.
if(TARGET calbench AND TARGET calbenchd)
  add_test(NAME store.postgresql_module
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/test_postgres_module.sh $<TARGET_FILE:calbench>
                   $<TARGET_FILE:calbenchd> $<TARGET_FILE:calbench_store_postgresql>)
  set_tests_properties(store.postgresql_module PROPERTIES TIMEOUT 60)
endif()
