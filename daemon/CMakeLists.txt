find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
find_package(spdlog REQUIRED)

# calbench_engine: plan, campaign (engine/), the run's recorder and its sinks (run/); no HTTP.
file(GLOB engine_sources CONFIGURE_DEPENDS engine/*.cpp run/*.cpp)
add_library(calbench_engine STATIC ${engine_sources})
target_include_directories(calbench_engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(calbench_engine PUBLIC calbench_records calbench_sequences calbench_instruments calbench_calibration_io calbench_jsonio
                      nlohmann_json::nlohmann_json Threads::Threads PRIVATE calbench_warnings)
# The webhook sink (run/webhook_sink.cpp): Boost.Beast's HTTP client, and its lines to the log.
target_link_libraries(calbench_engine PRIVATE calbench_asio spdlog::spdlog)
# The record store's sink and the StoredRun of a run directory (run/store_sink.*, run/stored_run.*):
# the store's interface, and OpenSSL's SHA-256 of calibration.json (libssl-dev, a Depends of
# libpq-dev).
find_package(OpenSSL REQUIRED)
target_link_libraries(calbench_engine PUBLIC calbench_store PRIVATE OpenSSL::Crypto)

# The dashboard (daemon/web/), Debian's Chart.js and the shipped sequences, embedded in calbenchd
# at build time (web/embed.cmake): the page needs no network and no files beside the binary.
set(CALBENCH_CHARTJS /usr/share/javascript/chart.js/chart.min.js CACHE FILEPATH
    "Chart.js (UMD build) embedded in the dashboard")
if(NOT EXISTS ${CALBENCH_CHARTJS})
  message(FATAL_ERROR "Chart.js for the dashboard is missing: ${CALBENCH_CHARTJS} does not exist. "
          "Install Debian's libjs-chart.js (`make deps` does), or point -DCALBENCH_CHARTJS at "
          "Chart.js 3's chart.min.js.")
endif()
set(web_dir ${CMAKE_CURRENT_SOURCE_DIR}/web)
set(web_manifest "asset|/|text/html|${web_dir}/index.html
asset|/dashboard.css|text/css|${web_dir}/dashboard.css
asset|/dashboard.js|text/javascript|${web_dir}/dashboard.js
asset|/events.js|text/javascript|${web_dir}/events.js
asset|/charts.js|text/javascript|${web_dir}/charts.js
asset|/bench.js|text/javascript|${web_dir}/bench.js
asset|/form.js|text/javascript|${web_dir}/form.js
asset|/records.js|text/javascript|${web_dir}/records.js
asset|/favicon.ico|image/svg+xml|${web_dir}/favicon.svg
asset|/chart.min.js|text/javascript|${CALBENCH_CHARTJS}
")
set(web_inputs ${web_dir}/index.html ${web_dir}/dashboard.css ${web_dir}/dashboard.js
    ${web_dir}/events.js ${web_dir}/charts.js ${web_dir}/bench.js
    ${web_dir}/form.js ${web_dir}/records.js ${web_dir}/favicon.svg
    ${CALBENCH_CHARTJS})
file(GLOB shipped_sequences CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/sequences/*.json)
list(FILTER shipped_sequences EXCLUDE REGEX "schema\\.json$")
foreach(q ${shipped_sequences})
  get_filename_component(q_name ${q} NAME)
  string(APPEND web_manifest "sequence|${q_name}|${q}\n")
  list(APPEND web_inputs ${q})
endforeach()
file(GENERATE OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/web_manifest.txt CONTENT "${web_manifest}")
add_custom_command(
  OUTPUT ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp
  COMMAND ${CMAKE_COMMAND} -DMANIFEST=${CMAKE_CURRENT_BINARY_DIR}/web_manifest.txt
          -DOUTPUT=${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp -P ${web_dir}/embed.cmake
  DEPENDS ${web_inputs} ${web_dir}/embed.cmake ${CMAKE_CURRENT_BINARY_DIR}/web_manifest.txt
  COMMENT "Embedding the dashboard, Chart.js and the shipped sequences"
  VERBATIM)

# calbench_tables: the text tables calbench prints and calbenchd answers as text/plain (a DUT's
# history), made from values without any I/O.
add_library(calbench_tables STATIC tables/text_table.cpp tables/history_table.cpp)
target_include_directories(calbench_tables PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/tables)
target_link_libraries(calbench_tables PUBLIC nlohmann_json::nlohmann_json PRIVATE calbench_calibration
                      calbench_warnings)

# calbenchd: the daemon.
add_executable(calbenchd calbenchd.cpp server/http_server.cpp server/http_api.cpp server/http_messages.cpp server/web_session.cpp
               ${CMAKE_CURRENT_BINARY_DIR}/web_assets.cpp)
target_include_directories(calbenchd PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/server)
target_link_libraries(calbenchd PRIVATE calbench_engine CLI11::CLI11 spdlog::spdlog PkgConfig::SYSTEMD
                      calbench_asio calbench_warnings)
target_compile_definitions(calbenchd PRIVATE CALBENCH_VERSION="${CALBENCH_VERSION}")
# The lab's records under /api/v1 (server/http_records.*, server/dut_history.*): the record store,
# and the drift math of the calibration room.
target_sources(calbenchd PRIVATE server/http_records.cpp server/dut_history.cpp)
target_link_libraries(calbenchd PRIVATE calbench_store calbench_calibration calbench_tables)

# calbench_client: talking to calbenchd and starting the bench's processes (CLI and tests).
add_library(calbench_client STATIC cli/http_client.cpp cli/child_process.cpp cli/client_options.cpp)
target_include_directories(calbench_client PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/cli)
target_link_libraries(calbench_client PUBLIC calbench_base CLI11::CLI11 Threads::Threads PRIVATE calbench_asio calbench_warnings)

# calbench: the command-line client.
add_executable(calbench cli/main.cpp cli/calibrate_command.cpp cli/apply_command.cpp cli/table.cpp
               cli/output_file.cpp cli/run_commands.cpp cli/replay_command.cpp cli/bench_command.cpp
               cli/records_command.cpp cli/records_registry.cpp cli/records_history.cpp
               cli/records_client.cpp)
# calbench_engine: the budget inputs of `calibrate`, and `calbench bench --config --probe` (the
# hardware bench and its checks).
target_link_libraries(calbench PRIVATE calbench_client calbench_calibration_io calbench_jsonio
                      calbench_engine calbench_tables calbench_warnings)
target_compile_definitions(calbench PRIVATE CALBENCH_VERSION="${CALBENCH_VERSION}")
