# The Debian package: cpack from the binaries already built, unpacked into a scratch root,
# the executables run from there, the unit's paths and the package's Depends checked.
find_program(CALBENCH_DPKG_DEB dpkg-deb)
find_program(CALBENCH_CPACK cpack HINTS ${CMAKE_COMMAND}/..)
if(CALBENCH_DPKG_DEB AND TARGET calbenchd AND TARGET calbench)
  add_test(NAME packaging.deb
           COMMAND sh ${CMAKE_CURRENT_SOURCE_DIR}/test_deb.sh ${CMAKE_BINARY_DIR} ${CALBENCH_CPACK}
                   ${CALBENCH_VERSION})
  set_tests_properties(packaging.deb PROPERTIES TIMEOUT 180)
endif()
