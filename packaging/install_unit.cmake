# Installs config/calbenchd.service with ExecStart= naming the installed calbenchd. Run by
# `cmake --install` and by cpack with calbench_unit_source, _bindir and _work set.
file(READ "${calbench_unit_source}" unit)
string(REPLACE "/usr/local/bin/calbenchd" "${CMAKE_INSTALL_PREFIX}/${calbench_unit_bindir}/calbenchd"
       unit "${unit}")
file(MAKE_DIRECTORY "${calbench_unit_work}")
file(WRITE "${calbench_unit_work}/calbenchd.service" "${unit}")
file(INSTALL DESTINATION "${CMAKE_INSTALL_PREFIX}/lib/systemd/system" TYPE FILE
     PERMISSIONS OWNER_READ OWNER_WRITE GROUP_READ WORLD_READ
     FILES "${calbench_unit_work}/calbenchd.service")
