# calbench_sim: the simulated bench (physics, stages, 34401A, servers, faults, replay);
# calbench-sim: its command line. Asio is not used: one poll() loop serves every endpoint.
file(GLOB sim_sources CONFIGURE_DEPENDS src/*.cpp)
list(FILTER sim_sources EXCLUDE REGEX ".*/main\\.cpp$")
find_package(spdlog REQUIRED)
add_library(calbench_sim STATIC ${sim_sources})
target_include_directories(calbench_sim PUBLIC include)
target_link_libraries(calbench_sim
  PUBLIC calbench_instruments calbench_calibration
  PRIVATE calbench_records PkgConfig::MODBUS spdlog::spdlog nlohmann_json::nlohmann_json Threads::Threads
          calbench_warnings)

add_executable(calbench-sim src/main.cpp)
target_link_libraries(calbench-sim PRIVATE calbench_sim CLI11::CLI11 spdlog::spdlog
                      nlohmann_json::nlohmann_json calbench_warnings)
