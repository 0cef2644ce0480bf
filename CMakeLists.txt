cmake_minimum_required(VERSION 3.25)
project(calbench VERSION 0.1.0 LANGUAGES CXX)

set(CMAKE_CXX_STANDARD 20)
set(CMAKE_CXX_STANDARD_REQUIRED ON)
set(CMAKE_CXX_EXTENSIONS OFF)
set(CMAKE_EXPORT_COMPILE_COMMANDS ON)
if(NOT CMAKE_BUILD_TYPE)
  set(CMAKE_BUILD_TYPE RelWithDebInfo)
endif()
# Line tables only: backtraces, gdb and perf keep file:line, and the build takes a third less
# time than with full -g (GCC 12 on this project: http_server.cpp 49 s -> 35 s of CPU,
# uncertainty.cpp 16.5 s -> 10.7 s). Flags given on the command line are left alone.
if(CMAKE_CXX_FLAGS_RELWITHDEBINFO STREQUAL "-O2 -g -DNDEBUG")
  set(CMAKE_CXX_FLAGS_RELWITHDEBINFO "-O2 -g1 -DNDEBUG" CACHE STRING
      "Flags of RelWithDebInfo builds (line tables only)" FORCE)
endif()

set(CMAKE_RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/bin)

# ccache unless a launcher is given (-DCMAKE_CXX_COMPILER_LAUNCHER=...). It caches a file that
# includes a precompiled header (cmake/BuildTime.cmake) only with these two sloppinesses.
find_program(CCACHE_PROGRAM ccache)
if(CCACHE_PROGRAM AND NOT CMAKE_CXX_COMPILER_LAUNCHER)
  set(CMAKE_CXX_COMPILER_LAUNCHER ${CMAKE_COMMAND} -E env CCACHE_SLOPPINESS=pch_defines,time_macros
      ${CCACHE_PROGRAM})
endif()

# Warnings are errors on our code only; third-party headers come in as SYSTEM.
add_library(calbench_warnings INTERFACE)
# GCC 12 at -O2 reports -Wmaybe-uninitialized inside nlohmann-json's and Eigen's inlined
# templates (GCC bugs 105562, 107138): false positives in headers we do not own, so that one
# warning is off; everything else stays an error.
target_compile_options(calbench_warnings INTERFACE -Wall -Wextra -Werror -Wno-maybe-uninitialized)

# --- sanitizer and fuzzing builds (cmake/Sanitizers.cmake: CALBENCH_SANITIZE, CALBENCH_FUZZ) ---
include(${CMAKE_CURRENT_SOURCE_DIR}/cmake/Sanitizers.cmake)
# --- end of sanitizer and fuzzing builds ---

# Boost 1.74's Asio uses std::exchange without including <utility> (GCC 12, C++20).
# A target with a precompiled header has <utility> at its top instead (cmake/BuildTime.cmake).
add_library(calbench_asio INTERFACE)
target_compile_options(calbench_asio INTERFACE
  "$<$<NOT:$<BOOL:$<TARGET_PROPERTY:CALBENCH_PCH_HAS_UTILITY>>>:SHELL:-include utility>")
target_compile_definitions(calbench_asio INTERFACE BOOST_ASIO_NO_DEPRECATED)

find_package(Eigen3 3.3 REQUIRED NO_MODULE)
find_package(nlohmann_json 3 REQUIRED)
find_package(CLI11 REQUIRED)
find_package(GTest REQUIRED)
find_package(benchmark REQUIRED)
find_package(Threads REQUIRED)

set(CALBENCH_VERSION ${PROJECT_VERSION})

include(CTest)

# Below everything: one of each small concept (base/CMakeLists.txt), and bounded JSON parsing,
# which every folder needs (jsonio/CMakeLists.txt).
add_subdirectory(base)
add_subdirectory(jsonio)
# Where the record store's PostgreSQL module is installed (packaging/CMakeLists.txt) and, relative
# to the executables' directory, where they look for it (store/CMakeLists.txt); the build tree
# keeps the same layout.
include(GNUInstallDirs)
# lib/calbench, a directory of calbench's own (/usr/lib/calbench in the package, as Debian keeps a
# package's private modules), not the multiarch library directory.
set(CALBENCH_MODULE_DIR lib/calbench)
file(RELATIVE_PATH CALBENCH_MODULE_DIR_FROM_BIN /prefix/${CMAKE_INSTALL_BINDIR}
     /prefix/${CALBENCH_MODULE_DIR})
# The record store (store/CMakeLists.txt): SQLite and PostgreSQL behind one interface, on base.
add_subdirectory(store)

# The folders to build, in dependency order; a developer may build a subset while another
# folder is in pieces (-DCALBENCH_COMPONENTS="calibration;daemon").
set(CALBENCH_COMPONENTS "calibration;instruments;sequences;simulator;daemon" CACHE STRING
    "calbench folders to build")
foreach(dir ${CALBENCH_COMPONENTS})
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
  # The journal's records (records/): above calibration, below simulator and daemon.
  if(dir STREQUAL "calibration")
    add_subdirectory(records)
  endif()
endforeach()
# install() rules and the Debian package (cpack -G DEB), once every target exists.
add_subdirectory(packaging)
if(BUILD_TESTING)
  add_subdirectory(tests)
endif()

# Precompiled headers and the tests' own code at -O1, once every target exists.
include(${CMAKE_CURRENT_SOURCE_DIR}/cmake/BuildTime.cmake)
calbench_speed_up_build()
