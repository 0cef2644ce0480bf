# calbench_instruments: endpoint URIs, transports, the SCPI session and 34401A driver, the
# Modbus stage and its register-map profiles. Asio and libmodbus stay inside src/ (pimpl).
find_package(Boost 1.74 REQUIRED)
find_package(PkgConfig REQUIRED)
pkg_check_modules(MODBUS REQUIRED IMPORTED_TARGET GLOBAL libmodbus)

# The bench-config JSON Schema is embedded, as the sequences' is (jsonio/CMakeLists.txt).
calbench_embed_schema(${CMAKE_CURRENT_SOURCE_DIR}/bench.schema.json
                      ${CMAKE_CURRENT_BINARY_DIR}/bench_schema_text.cpp calbench::instruments
                      bench_schema_text)

file(GLOB instruments_sources CONFIGURE_DEPENDS src/*.cpp)
add_library(calbench_instruments STATIC ${instruments_sources}
            ${CMAKE_CURRENT_BINARY_DIR}/bench_schema_text.cpp)
target_include_directories(calbench_instruments PUBLIC include)
target_link_libraries(calbench_instruments
  PUBLIC calbench_calibration calbench_jsonio nlohmann_json::nlohmann_json Threads::Threads
  PRIVATE calbench_jsonschema Boost::headers PkgConfig::MODBUS calbench_asio calbench_warnings)
