# The dashboard in headless Chromium (Debian's chromium, chromium-driver, python3-selenium)
# against the real calbenchd and calbench-sim. Exit 77 (skipped, with the reason printed) only
# when Chromium cannot start. Screenshots go to the build tree: tests/browser/artifacts/.
if(TARGET calbench-sim AND TARGET calbenchd)
  add_test(NAME browser.dashboard
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_dashboard.py)
  set_tests_properties(browser.dashboard PROPERTIES
    ENVIRONMENT "CALBENCH_SIM=$<TARGET_FILE:calbench-sim>;CALBENCH_DAEMON=$<TARGET_FILE:calbenchd>;CALBENCH_SOURCE_DIR=${PROJECT_SOURCE_DIR};CALBENCH_ARTIFACT_DIR=${CMAKE_CURRENT_BINARY_DIR}/artifacts;PYTHONDONTWRITEBYTECODE=1"
    SKIP_RETURN_CODE 77
    TIMEOUT 300)
  # The report of a real run (config/sim-multisensor.json, sequences/multisensor-noise.json):
  # Chromium renders it and it holds every number of calibration.json; it prints to A4 PDF.
  add_test(NAME browser.report_render
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_report_render.py)
  set_tests_properties(browser.report_render PROPERTIES
    ENVIRONMENT "CALBENCH_SIM=$<TARGET_FILE:calbench-sim>;CALBENCH_DAEMON=$<TARGET_FILE:calbenchd>;CALBENCH_SOURCE_DIR=${PROJECT_SOURCE_DIR};CALBENCH_ARTIFACT_DIR=${CMAKE_CURRENT_BINARY_DIR}/artifacts;PYTHONDONTWRITEBYTECODE=1"
    SKIP_RETURN_CODE 77
    TIMEOUT 180)
  # The dashboard's lab records (daemon/web/records.js): a DUT's trend charts with U bars, the
  # equipment's due dates.
  add_test(NAME browser.dut_page
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_dut_page.py)
  set_tests_properties(browser.dut_page PROPERTIES
    ENVIRONMENT "CALBENCH_SIM=$<TARGET_FILE:calbench-sim>;CALBENCH_DAEMON=$<TARGET_FILE:calbenchd>;CALBENCH_SOURCE_DIR=${PROJECT_SOURCE_DIR};CALBENCH_ARTIFACT_DIR=${CMAKE_CURRENT_BINARY_DIR}/artifacts;PYTHONDONTWRITEBYTECODE=1"
    SKIP_RETURN_CODE 77
    TIMEOUT 180)

  # The report printed to PDF as a draft and as a certificate (issue 23 item 6): page n of m and
  # the identification on every page, the annexes printed, a PNG to look at.
  add_executable(write_certificate write_certificate.cpp)
  target_link_libraries(write_certificate PRIVATE calbench_engine calbench_warnings)
  add_test(NAME browser.certificate_render
           COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/test_certificate_render.py)
  set_tests_properties(browser.certificate_render PROPERTIES
    ENVIRONMENT "CALBENCH_SIM=$<TARGET_FILE:calbench-sim>;CALBENCH_DAEMON=$<TARGET_FILE:calbenchd>;CALBENCH_WRITE_CERTIFICATE=$<TARGET_FILE:write_certificate>;CALBENCH_SOURCE_DIR=${PROJECT_SOURCE_DIR};CALBENCH_ARTIFACT_DIR=${CMAKE_CURRENT_BINARY_DIR}/artifacts;PYTHONDONTWRITEBYTECODE=1"
    SKIP_RETURN_CODE 77
    TIMEOUT 240)
endif()
