# What a fresh 2-core machine spends building the project (`make test` in CI starts from an
# empty ccache). Two things, applied to every target once all of them exist
# (calbench_speed_up_build() at the end of the top CMakeLists.txt), so that no folder's
# CMakeLists.txt has to know:
#
# - Precompiled headers for the third-party headers nearly every file includes: nlohmann-json
#   and the standard library everywhere, GoogleTest in the tests, Eigen in the calibration
#   library. Each product target of three files or more has its own; the tests share one
#   (REUSE_FROM), as their flags are the same. CALBENCH_PCH=OFF builds without them (the fuzzing build with clang does:
#   clang's precompiled headers refuse a macro defined differently on the command line).
# - The tests' own code at -O1: it is parsed and instantiated once and run once, its speed is not
#   what is measured. The libraries the tests link, and every bench_* benchmark, stay at the
#   build type's level (-O2).
#
# A precompiled header must be the first thing a file includes, so Boost.Asio's `-include
# utility` (calbench_asio) is left out of a target that has one: <utility> opens every
# precompiled header instead (CALBENCH_PCH_HAS_UTILITY).
include_guard(GLOBAL)

if(CALBENCH_FUZZ OR NOT CMAKE_CXX_COMPILER_ID STREQUAL "GNU")
  set(calbench_pch_default OFF)
else()
  set(calbench_pch_default ON)
endif()
option(CALBENCH_PCH "Precompiled headers for the third-party headers (GCC)" ${calbench_pch_default})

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
    # GCC 12 loses the system-header mark of what comes from a precompiled header when it warns
    # from the middle end: libstdc++'s own std::string operator+ then trips -Warray-bounds
    # (as canonical/mir issue 2987 also met), which the same file without the header does not.
    # Off with the header; the sanitizer builds still check bounds at run time.
    target_compile_options(calbench_warnings INTERFACE -Wno-array-bounds)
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
    if(NOT CALBENCH_PCH OR target MATCHES "^fuzz_")
      continue()
    endif()
    if(is_test_code AND (with_gtest_main OR with_gtest))
      target_precompile_headers(${target} REUSE_FROM calbench_test_pch)
    else()
      # A header of its own pays for itself from some three files on.
      get_target_property(sources ${target} SOURCES)
      list(FILTER sources INCLUDE REGEX "\\.(cpp|cc|cxx)$")
      list(LENGTH sources source_count)
      if(source_count LESS 3)
        continue()
      endif()
      set(headers ${calbench_pch_std_headers})
      list(APPEND headers <nlohmann/json.hpp>)
      calbench_links(${target} Eigen3::Eigen with_eigen)
      if(with_eigen)
        list(APPEND headers <Eigen/Dense>)
      endif()
      target_precompile_headers(${target} PRIVATE ${headers})
    endif()
    set_target_properties(${target} PROPERTIES CALBENCH_PCH_HAS_UTILITY ON)
  endforeach()
endfunction()
