# Tests of calbench_sim and calbench-sim. Unit tests run in-process; the integration tests
# start the real executable and talk to it with Debian's pymodbus / pyserial (/usr/bin/python3).
add_executable(test_simulator_unit
  test_kinematics.cpp test_bench_config.cpp test_stage_model.cpp test_meter_34401a.cpp
  test_meter_34401a_table.cpp
  test_physics_calibration.cpp test_multisensor_noise.cpp test_event_loop.cpp
  test_environment_model.cpp)
target_link_libraries(test_simulator_unit PRIVATE calbench_sim calbench_calibration_io
                      GTest::gtest_main calbench_warnings)
target_compile_definitions(test_simulator_unit PRIVATE
  CALBENCH_SOURCE_DIR="${CMAKE_SOURCE_DIR}")
gtest_discover_tests(test_simulator_unit DISCOVERY_TIMEOUT 30)

# Third-party clients against the real executable: Debian's pymodbus and pyserial live in
# /usr/bin/python3, not in the pyenv python3 on PATH.
foreach(script test_pymodbus_stage test_pyserial_meter test_faults test_replay test_cli test_config_input)
  add_test(NAME simulator.python.${script}
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/python/${script}.py)
  set_tests_properties(simulator.python.${script} PROPERTIES
    ENVIRONMENT "CALBENCH_SIM=$<TARGET_FILE:calbench-sim>;CALBENCH_SOURCE_DIR=${CMAKE_SOURCE_DIR};PYTHONDONTWRITEBYTECODE=1"
    TIMEOUT 120)
endforeach()

add_executable(test_simulator_e2e test_sim_end_to_end.cpp)
target_link_libraries(test_simulator_e2e PRIVATE calbench_instruments calbench_calibration
                      PkgConfig::MODBUS nlohmann_json::nlohmann_json GTest::gtest_main
                      calbench_warnings)
target_compile_definitions(test_simulator_e2e PRIVATE
  CALBENCH_SOURCE_DIR="${CMAKE_SOURCE_DIR}" CALBENCH_SIM="$<TARGET_FILE:calbench-sim>")
add_dependencies(test_simulator_e2e calbench-sim)
gtest_discover_tests(test_simulator_e2e DISCOVERY_TIMEOUT 30)
