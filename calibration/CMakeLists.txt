# calbench_calibration: pure math on Eigen, no I/O.
file(GLOB calibration_sources CONFIGURE_DEPENDS src/math/*.cpp)
add_library(calbench_calibration STATIC ${calibration_sources})
target_include_directories(calbench_calibration PUBLIC include)
target_link_libraries(calbench_calibration PUBLIC calbench_base PRIVATE Eigen3::Eigen Threads::Threads
                      calbench_warnings)

# calbench_calibration_io: the readings CSV and the calibration JSON.
file(GLOB calibration_io_sources CONFIGURE_DEPENDS src/io/*.cpp)
add_library(calbench_calibration_io STATIC ${calibration_io_sources})
target_link_libraries(calbench_calibration_io PUBLIC calbench_calibration nlohmann_json::nlohmann_json
                      PRIVATE calbench_jsonio calbench_warnings)

# Writes the shipped example data set (calibration/data/README.md).
add_executable(make-paper-example tools/make_paper_example.cpp)
target_link_libraries(make-paper-example PRIVATE calbench_calibration calbench_warnings)
