# The machine: every module and tool the tests use comes from a Debian package that `make deps`
# installs (the Makefile's PACKAGES and their Depends). One clear failure naming the package,
# instead of a ModuleNotFoundError in each test that needs it.
add_test(NAME environment.test_dependencies
         COMMAND /usr/bin/python3 ${CMAKE_CURRENT_SOURCE_DIR}/check_test_dependencies.py
                 ${CMAKE_SOURCE_DIR})
set_tests_properties(environment.test_dependencies PROPERTIES
  ENVIRONMENT "PYTHONDONTWRITEBYTECODE=1" TIMEOUT 60)
