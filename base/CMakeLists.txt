# calbench_base: below everything, one of each small concept that several rooms need: an enum's
# names (enum_names.hpp), whole-file reads and atomic writes (files.hpp), times and durations as
# text (time_text.hpp), a child process (child_process.hpp), an error that carries every problem
# found (problems_error.hpp), percent-escapes read (percent_escapes.hpp). Standard library and
# POSIX only.
add_library(calbench_base STATIC src/files.cpp src/time_text.cpp src/child_process.cpp
            src/percent_escapes.cpp)
target_include_directories(calbench_base PUBLIC include)
target_link_libraries(calbench_base PRIVATE calbench_warnings)
