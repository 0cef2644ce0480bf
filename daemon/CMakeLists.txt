# calbench: the command-line client (offline calibration now; the daemon's client later).
file(GLOB cli_sources CONFIGURE_DEPENDS cli/*.cpp)
add_executable(calbench ${cli_sources})
target_link_libraries(calbench PRIVATE calbench_calibration_io CLI11::CLI11 calbench_warnings)
target_compile_definitions(calbench PRIVATE CALBENCH_VERSION="${CALBENCH_VERSION}")
