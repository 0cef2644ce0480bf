# calbench_sequences: the sequence file format calbench.sequence/1. The JSON Schema is embedded
# at build time so that the daemon needs no source tree at run time; valijson stays inside
# src/schema_validation.cpp (header-only and slow to compile).
if(NOT VALIJSON_INCLUDE_DIR)
  message(FATAL_ERROR "calbench_sequences needs valijson: configure with "
          "-DVALIJSON_INCLUDE_DIR=<dir holding valijson/validator.hpp> (`make deps` unpacks it "
          "into build/third_party/valijson/usr/include)")
endif()
if(NOT EXISTS ${VALIJSON_INCLUDE_DIR}/valijson/validator.hpp)
  message(FATAL_ERROR "VALIJSON_INCLUDE_DIR=${VALIJSON_INCLUDE_DIR} holds no "
          "valijson/validator.hpp (run `make deps`)")
endif()

set(sequence_schema ${CMAKE_CURRENT_SOURCE_DIR}/sequence.schema.json)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${sequence_schema})
file(READ ${sequence_schema} CALBENCH_SEQUENCE_SCHEMA)
if(CALBENCH_SEQUENCE_SCHEMA MATCHES "\\)calbench_schema\"")
  message(FATAL_ERROR "${sequence_schema} contains the raw-string delimiter )calbench_schema\"")
endif()
configure_file(src/schema_text.cpp.in ${CMAKE_CURRENT_BINARY_DIR}/schema_text.cpp @ONLY)

file(GLOB sequences_sources CONFIGURE_DEPENDS src/*.cpp)
add_library(calbench_sequences STATIC ${sequences_sources}
            ${CMAKE_CURRENT_BINARY_DIR}/schema_text.cpp)
target_include_directories(calbench_sequences PUBLIC include PRIVATE src)
target_include_directories(calbench_sequences SYSTEM PRIVATE ${VALIJSON_INCLUDE_DIR})
target_link_libraries(calbench_sequences
  PUBLIC calbench_calibration calbench_instruments nlohmann_json::nlohmann_json
  PRIVATE calbench_warnings)
