# calbench_records: the journal's records as value types, their JSON form, the journal's
# writer and reader, and the events the engine publishes. The only code that knows the
# journal's keys; below daemon/ and simulator/, above calibration (its value types and the
# readings CSV's numbers).
add_library(calbench_records STATIC src/records.cpp src/journal.cpp src/events.cpp src/run_info.cpp
            src/conditions.cpp)
target_include_directories(calbench_records PUBLIC include)
target_link_libraries(calbench_records PUBLIC calbench_calibration nlohmann_json::nlohmann_json
                      PRIVATE calbench_jsonio calbench_warnings)
