# calbench_sequences: the sequence file format calbench.sequence/1. The JSON Schema is embedded
# at build time so that the daemon needs no source tree at run time (jsonio/CMakeLists.txt);
# calbench_jsonschema validates against it.
calbench_embed_schema(${CMAKE_CURRENT_SOURCE_DIR}/sequence.schema.json
                      ${CMAKE_CURRENT_BINARY_DIR}/schema_text.cpp calbench::sequences
                      sequence_schema_text)

file(GLOB sequences_sources CONFIGURE_DEPENDS src/*.cpp)
add_library(calbench_sequences STATIC ${sequences_sources}
            ${CMAKE_CURRENT_BINARY_DIR}/schema_text.cpp)
target_include_directories(calbench_sequences PUBLIC include PRIVATE src)
target_link_libraries(calbench_sequences
  PUBLIC calbench_calibration calbench_instruments nlohmann_json::nlohmann_json
  PRIVATE calbench_jsonschema calbench_warnings)
