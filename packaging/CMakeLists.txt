# Installing calbench, and its Debian package (`cpack -G DEB` in the build tree;
# docs/operations.md, "Installing"). Paths below are relative to the prefix (/usr in the
# package, /usr/local by default for `cmake --install`), so that the unit's ExecStart names the
# calbenchd installed.
include(GNUInstallDirs)

# `make install` and cpack do not build `all` first: the package is made from the binaries the
# build already has (ctest's packaging test must not rebuild them).
set(CMAKE_SKIP_INSTALL_ALL_DEPENDENCY TRUE CACHE BOOL "install without building all first")

set(calbench_executables)
foreach(t calbenchd calbench calbench-sim)
  if(TARGET ${t})
    list(APPEND calbench_executables ${t})
  endif()
endforeach()
install(TARGETS ${calbench_executables} RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# The record store's PostgreSQL backend, a module the executables load from bin/../lib/calbench
# when they open a postgresql: location (store/src/postgres_module.hpp): /usr/lib/calbench in
# the package, a directory of calbench's own (not the multiarch library directory).
if(TARGET calbench_store_postgresql)
  install(TARGETS calbench_store_postgresql LIBRARY DESTINATION ${CALBENCH_MODULE_DIR})
endif()

set(CALBENCH_DATA_DIR ${CMAKE_INSTALL_DATADIR}/calbench)
# Every sequence the daemon offers (daemon/CMakeLists.txt embeds the same files for the
# dashboard's start form), and every bench config of config/ as an example.
file(GLOB calbench_sequences CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/sequences/*.json)
list(FILTER calbench_sequences EXCLUDE REGEX "schema\\.json$")
install(FILES ${calbench_sequences} DESTINATION ${CALBENCH_DATA_DIR}/sequences)
install(FILES ${PROJECT_SOURCE_DIR}/sequences/sequence.schema.json
              ${PROJECT_SOURCE_DIR}/instruments/bench.schema.json
        DESTINATION ${CALBENCH_DATA_DIR}/schemas)
file(GLOB calbench_bench_examples CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/config/*.json)
install(FILES ${calbench_bench_examples} DESTINATION ${CALBENCH_DATA_DIR}/examples)
install(FILES ${PROJECT_SOURCE_DIR}/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR})
# The reference the README links to, as docs/ beside it (so that its links hold).
install(DIRECTORY ${PROJECT_SOURCE_DIR}/docs DESTINATION ${CMAKE_INSTALL_DOCDIR})
install(FILES ${PROJECT_SOURCE_DIR}/config/README.md DESTINATION ${CMAKE_INSTALL_DOCDIR} RENAME config.md)
install(FILES ${PROJECT_SOURCE_DIR}/config/WIRING.md DESTINATION ${CMAKE_INSTALL_DOCDIR})

# The unit: config/calbenchd.service as it is in the repository (for a copy by hand into
# /etc/systemd/system, it names /usr/local/bin), with ExecStart rewritten at install time to
# the prefix it is installed under (CPack installs with DESTDIR, so the prefix is the final one).
install(CODE "
  set(calbench_unit_source \"${PROJECT_SOURCE_DIR}/config/calbenchd.service\")
  set(calbench_unit_bindir \"${CMAKE_INSTALL_BINDIR}\")
  set(calbench_unit_work \"${CMAKE_CURRENT_BINARY_DIR}/unit\")
")
install(SCRIPT ${CMAKE_CURRENT_SOURCE_DIR}/install_unit.cmake)

# --- the Debian package --------------------------------------------------------------------
set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME calbench)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_VENDOR calbench)
set(CPACK_PACKAGE_CONTACT "calbench maintainers <calbench@localhost>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY
    "accelerometer calibration by the multiposition (tumble) test: daemon, client, simulator")
set(CPACK_DEBIAN_PACKAGE_DESCRIPTION
    "accelerometer calibration by the multiposition (tumble) test
calbenchd drives a Modbus rotary stage and HP 34401A multimeters through a tumble
calibration campaign behind an HTTP API, under systemd; calbench is its client and
computes the paper's constants, the IEEE 1293 tumble model, the matrix and norm
models offline; calbench-sim simulates the bench on the instruments' protocols.")
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_SET_DESTDIR ON)
set(CPACK_INSTALL_PREFIX /usr)
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
# Debian 12's packages of the shared libraries the executables link (the packaging test checks
# every NEEDED library against this list); adduser-free: useradd is in passwd (required).
# libsqlite3-0 and libpq5: the record store (store/; libpq5 for its PostgreSQL module); libssl3: the
# SHA-256 of a run's calibration.json in its record (daemon/run/stored_run.cpp).
set(CPACK_DEBIAN_PACKAGE_DEPENDS
    "libc6 (>= 2.36), libstdc++6 (>= 12), libgcc-s1, libmodbus5 (>= 3.1), libsystemd0, libspdlog1.10, libfmt9, libsqlite3-0 (>= 3.40), libpq5, libssl3, passwd")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${CMAKE_CURRENT_SOURCE_DIR}/debian/postinst ${CMAKE_CURRENT_SOURCE_DIR}/debian/prerm
    ${CMAKE_CURRENT_SOURCE_DIR}/debian/postrm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION TRUE)
# CI time: stripped executables (the debug information is most of their size) and gzip, which
# is several times faster than xz for a few megabytes more.
set(CPACK_STRIP_FILES TRUE)
set(CPACK_DEBIAN_COMPRESSION_TYPE gzip)
set(CPACK_PACKAGE_DIRECTORY ${CMAKE_BINARY_DIR}/packages)
include(CPack)
