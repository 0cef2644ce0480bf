# Sanitizer and fuzzing builds (`make sanitize`, `make fuzz`): compile and link options for every
# target, our code and the tests alike, so that a report carries the whole stack. Included after
# calbench_warnings is defined and before any other target.
#
#   -DCALBENCH_SANITIZE=address   ASan + UBSan (every UBSan check fatal, float-cast-overflow too)
#   -DCALBENCH_SANITIZE=thread    TSan
#   -DCALBENCH_FUZZ=ON            clang: every target with coverage for libFuzzer plus ASan and
#                                 UBSan; the harnesses of tests/fuzz link libFuzzer's main
#
# CALBENCH_SANITIZED is ON in any of these builds: tests whose subject the sanitizer's runtime
# changes (a heap count, a package whose Depends would name libasan) skip on it, saying why.
set(CALBENCH_SANITIZE "" CACHE STRING "Sanitizer build: empty, address (ASan + UBSan) or thread")
set_property(CACHE CALBENCH_SANITIZE PROPERTY STRINGS "" address thread)
option(CALBENCH_FUZZ "Build with libFuzzer coverage (clang) and the fuzz harnesses' fuzzers" OFF)

set(calbench_ubsan_checks undefined,float-cast-overflow)
set(CALBENCH_SANITIZED OFF)
if(CALBENCH_FUZZ)
  if(NOT CMAKE_CXX_COMPILER_ID STREQUAL "Clang")
    message(FATAL_ERROR "CALBENCH_FUZZ needs clang (libFuzzer): configure with "
            "-DCMAKE_CXX_COMPILER=clang++-14")
  endif()
  set(CALBENCH_SANITIZED ON)
  # The fuzzing build looks for crashes, not for clang's opinions: the g++ builds keep -Werror,
  # here warnings stay warnings (appended after calbench_warnings' -Werror, so that they win).
  set_property(TARGET calbench_warnings APPEND PROPERTY INTERFACE_COMPILE_OPTIONS -Wno-error
               -Wno-unknown-warning-option)
  add_compile_options(-fsanitize=fuzzer-no-link,address,${calbench_ubsan_checks}
                      -fno-sanitize-recover=all -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,${calbench_ubsan_checks})
elseif(CALBENCH_SANITIZE STREQUAL "address")
  set(CALBENCH_SANITIZED ON)
  add_compile_options(-fsanitize=address,${calbench_ubsan_checks} -fno-sanitize-recover=all
                      -fno-omit-frame-pointer)
  add_link_options(-fsanitize=address,${calbench_ubsan_checks})
elseif(CALBENCH_SANITIZE STREQUAL "thread")
  set(CALBENCH_SANITIZED ON)
  # -g1 whatever the build type (the top CMakeLists.txt gives RelWithDebInfo the same): a
  # report's stacks need functions and lines, not the variables' types, which cost this
  # build's Asio and Beast heavy files most of their compile time.
  add_compile_options(-fsanitize=thread -fno-omit-frame-pointer -g1)
  add_link_options(-fsanitize=thread)
  # g++ 12 warns (-Wtsan, on by default) at every std::atomic_thread_fence, which TSan does not
  # model: Boost.Asio's std_fenced_block has them around each handler, so with -Werror nothing
  # that includes Asio compiles. The fences stay in the code; TSan judges those handoffs by the
  # scheduler's mutex, and a report that only a fence would explain goes to the suppressions
  # file, named and reasoned.
  set_property(TARGET calbench_warnings APPEND PROPERTY INTERFACE_COMPILE_OPTIONS -Wno-tsan)
elseif(NOT CALBENCH_SANITIZE STREQUAL "")
  message(FATAL_ERROR "CALBENCH_SANITIZE is '${CALBENCH_SANITIZE}': empty, address or thread")
endif()
