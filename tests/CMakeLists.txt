include(GoogleTest)

# Each folder below holds the tests of one target; a folder's owner edits only its own file.
foreach(dir support base jsonio store calibration instruments sequences simulator daemon integration benchmarks
    environment browser packaging docs fuzz)
  if(NOT dir IN_LIST CALBENCH_COMPONENTS AND NOT dir MATCHES "support|base|jsonio|store|integration|benchmarks|environment|browser|packaging|docs|fuzz")
    continue()
  endif()
  if(EXISTS ${CMAKE_CURRENT_SOURCE_DIR}/${dir}/CMakeLists.txt)
    add_subdirectory(${dir})
  endif()
endforeach()
