# What a fresh 2-core machine spends building the project (`make test` in CI starts from an
# empty ccache). Three things, applied to every target once all of them exist
# (calbench_speed_up_build() at the end of the top CMakeLists.txt), so that no folder's
# CMakeLists.txt has to know:
#
# - One precompiled header for the tests (GoogleTest, nlohmann-json, the standard library), which
#   every test executable reuses (REUSE_FROM: their flags are the same). CALBENCH_PCH=OFF builds
#   without it (the fuzzing build with clang does). The product's own targets have none: GCC 12
#   loses the system-header mark of what a precompiled header brings when it warns from the
#   middle end, so libstdc++'s own std::string concatenation trips -Warray-bounds and
#   -Wstringop-overflow at -O2 (canonical/mir issue 2987 met the same), which the same file
#   without the header does not; the product keeps every warning, the tests build without those
#   two.
# - The tests' own code at -O1: it is parsed and instantiated once and run once, its speed is not
#   what is measured. The libraries the tests link, and every bench_* benchmark, stay at the
#   build type's level (-O2).
# - Every target's files compiled together, eight to a unity file: most of a file's time is the
#   same headers' templates (nlohmann-json, GoogleTest, the engine's own), instantiated once per
#   file. The product's files compile with the same flags; only what a file sees of the other
#   files' anonymous namespaces changes, and the skip list below keeps that apart.
#
# A precompiled header must be the first thing a file includes, so Boost.Asio's `-include
# utility` (calbench_asio) is left out of a test that has one: <utility> opens the precompiled
# header instead (CALBENCH_PCH_HAS_UTILITY).
include_guard(GLOBAL)

if(CALBENCH_FUZZ OR NOT CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set(calbench_pch_default OFF)
else()
  set(calbench_pch_default ON)
endif()
option(CALBENCH_PCH "Precompiled headers for the third-party headers (GCC)" ${calbench_pch_default})
option(CALBENCH_UNITY "Compile each target's files together, eight to a unity file (GCC)"
       ${calbench_pch_default})

# Files that define a helper under the same name as another file of their target (in an
# anonymous namespace, which a unity file shares), or that check what a header pulls in: each is
# compiled on its own. Paths from the top of the source tree.
set(calbench_unity_skip
    daemon/cli/records_history.cpp daemon/cli/table.cpp simulator/src/modbus_endpoint.cpp
    instruments/src/environment_sensor.cpp instruments/src/modbus_stage.cpp
    instruments/src/register_map_json.cpp calibration/src/math/matrix.cpp
    calibration/src/math/tumble.cpp daemon/server/http_records.cpp
    tests/daemon/test_store_sink.cpp tests/daemon/test_watchdog_check.cpp tests/daemon/test_conditions.cpp
    tests/daemon/test_plan_motion.cpp tests/daemon/test_tumble_convention.cpp tests/daemon/test_manager_resume_records.cpp
    tests/daemon/test_report_equipment.cpp
    tests/simulator/test_meter_34401a_table.cpp tests/simulator/test_physics_calibration.cpp
    tests/integration/test_daemon_lifecycle.cpp tests/integration/test_dashboard_session.cpp
    tests/instruments/test_headers.cpp tests/instruments/test_modbus_stage.cpp
    tests/calibration/test_cli.cpp tests/calibration/test_model_check.cpp tests/calibration/test_readings_csv.cpp
    tests/calibration/test_result_json_text.cpp tests/calibration/test_sample_rows.cpp)

set(calbench_pch_std_headers <utility> <string> <string_view> <vector> <map> <optional> <memory>
    <functional> <algorithm> <chrono> <filesystem> <fstream> <sstream> <stdexcept> <cmath>
    <cstdint> <mutex> <thread>)

# Every target defined in DIR and below.
function(calbench_targets_below dir out)
  get_property(targets DIRECTORY ${dir} PROPERTY BUILDSYSTEM_TARGETS)
  get_property(subdirs DIRECTORY ${dir} PROPERTY SUBDIRECTORIES)
  foreach(sub ${subdirs})
    calbench_targets_below(${sub} below)
    list(APPEND targets ${below})
  endforeach()
  set(${out} ${targets} PARENT_SCOPE)
endfunction()

# True when TARGET links LIBRARY directly (enough here: the tests name GTest themselves).
function(calbench_links target library out)
  get_target_property(libs ${target} LINK_LIBRARIES)
  if(libs AND "${library}" IN_LIST libs)
    set(${out} TRUE PARENT_SCOPE)
  else()
    set(${out} FALSE PARENT_SCOPE)
  endif()
endfunction()

function(calbench_speed_up_build)
  string(TOUPPER "${CMAKE_BUILD_TYPE}" build_type)
  set(optimised_build FALSE)
  if(build_type STREQUAL "RELWITHDEBINFO" OR build_type STREQUAL "RELEASE")
    set(optimised_build TRUE)
  endif()

  if(CALBENCH_PCH)
    # The tests' shared precompiled header, built once with the tests' flags.
    file(WRITE ${CMAKE_BINARY_DIR}/calbench_test_pch.cpp "// the tests' precompiled header\n")
    add_library(calbench_test_pch OBJECT ${CMAKE_BINARY_DIR}/calbench_test_pch.cpp)
    target_link_libraries(calbench_test_pch PRIVATE GTest::gtest nlohmann_json::nlohmann_json
                          calbench_warnings)
    target_precompile_headers(calbench_test_pch PRIVATE ${calbench_pch_std_headers}
                              <gtest/gtest.h> <nlohmann/json.hpp>)
    set_target_properties(calbench_test_pch PROPERTIES CALBENCH_PCH_HAS_UTILITY ON)
    if(optimised_build)
      target_compile_options(calbench_test_pch PRIVATE -O1)
    endif()
  endif()

  calbench_targets_below(${PROJECT_SOURCE_DIR} targets)
  foreach(target ${targets})
    get_target_property(type ${target} TYPE)
    if(NOT type MATCHES "^(EXECUTABLE|STATIC_LIBRARY|OBJECT_LIBRARY)$"
       OR target STREQUAL "calbench_test_pch")
      continue()
    endif()
    get_target_property(source_dir ${target} SOURCE_DIR)
    string(FIND "${source_dir}/" "${PROJECT_SOURCE_DIR}/tests/" test_pos)
    set(is_test_code FALSE)
    if(test_pos EQUAL 0 AND NOT target MATCHES "^(bench_|fuzz_)")
      set(is_test_code TRUE)
    endif()
    calbench_links(${target} GTest::gtest_main with_gtest_main)
    calbench_links(${target} GTest::gtest with_gtest)

    if(is_test_code AND optimised_build)
      target_compile_options(${target} PRIVATE -O1)
    endif()
    if(CALBENCH_UNITY AND NOT target MATCHES "^(bench_|fuzz_)")
      # A fixture in an anonymous namespace is no longer in "the main file" once included by
      # the unity file, which is all -Wsubobject-linkage looks at.
      set_target_properties(${target} PROPERTIES UNITY_BUILD ON UNITY_BUILD_BATCH_SIZE 8)
      target_compile_options(${target} PRIVATE -Wno-subobject-linkage)
      foreach(skipped ${calbench_unity_skip})
        set_source_files_properties(${PROJECT_SOURCE_DIR}/${skipped} TARGET_DIRECTORY
                                    ${target} PROPERTIES SKIP_UNITY_BUILD_INCLUSION ON)
      endforeach()
    endif()
    # is_test_code already leaves out the fuzz_ and bench_ targets.
    if(NOT CALBENCH_PCH OR NOT is_test_code OR NOT (with_gtest_main OR with_gtest))
      continue()
    endif()
    target_precompile_headers(${target} REUSE_FROM calbench_test_pch)
    set_target_properties(${target} PROPERTIES CALBENCH_PCH_HAS_UTILITY ON)
    # The same false positive in the tests' std::string concatenations, at -O1 too.
    target_compile_options(${target} PRIVATE -Wno-array-bounds -Wno-stringop-overflow)
  endforeach()
endfunction()
