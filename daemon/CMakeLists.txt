find_package(PkgConfig REQUIRED)
pkg_check_modules(SYSTEMD REQUIRED IMPORTED_TARGET libsystemd)
find_package(spdlog REQUIRED)

# calbench_engine: plan, campaign, journal, run files; no HTTP.
file(GLOB engine_sources CONFIGURE_DEPENDS engine/*.cpp)
add_library(calbench_engine STATIC ${engine_sources})
target_include_directories(calbench_engine PUBLIC ${CMAKE_CURRENT_SOURCE_DIR})
target_link_libraries(calbench_engine PUBLIC calbench_records calbench_sequences calbench_instruments calbench_calibration_io
                      nlohmann_json::nlohmann_json Threads::Threads PRIVATE calbench_warnings)

# calbenchd: the daemon.
add_executable(calbenchd calbenchd.cpp server/http_server.cpp)
target_link_libraries(calbenchd PRIVATE calbench_engine CLI11::CLI11 spdlog::spdlog PkgConfig::SYSTEMD
                      calbench_asio calbench_warnings)
target_compile_definitions(calbenchd PRIVATE CALBENCH_VERSION="${CALBENCH_VERSION}")

# calbench_client: talking to calbenchd and starting the bench's processes (CLI and tests).
add_library(calbench_client STATIC cli/http_client.cpp cli/child_process.cpp cli/client_options.cpp)
target_include_directories(calbench_client PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/cli)
target_link_libraries(calbench_client PUBLIC CLI11::CLI11 Threads::Threads PRIVATE calbench_asio calbench_warnings)

# calbench: the command-line client.
add_executable(calbench cli/main.cpp cli/calibrate_command.cpp cli/apply_command.cpp cli/table.cpp
               cli/output_file.cpp cli/run_commands.cpp cli/replay_command.cpp)
target_link_libraries(calbench PRIVATE calbench_client calbench_calibration_io calbench_jsonio
                      calbench_warnings)
target_compile_definitions(calbench PRIVATE CALBENCH_VERSION="${CALBENCH_VERSION}")
