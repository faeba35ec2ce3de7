# Broker tests (issue 16): fccmeshd --publish and libfccmesh's mqtt:// reader against a real
# mosquitto (Debian package mosquitto) on a free 127.0.0.1 port. Built when MQTT support is
# (libmosquitto-dev); skipped with a message when there is no mosquitto binary.
# the mapping and flags, no broker needed (also without libmosquitto)
fccmesh_test(broker_config SOURCES test_broker_config.c LIBS fcc_daemon TIMEOUT 60)
if(NOT FCCMESH_MOSQUITTO_USED)
  message(STATUS "fccmesh: broker tests: off (no libmosquitto)")
  return()
endif()
find_program(FCCMESH_MOSQUITTO_BIN mosquitto PATHS /usr/sbin /usr/local/sbin)
if(NOT FCCMESH_MOSQUITTO_BIN)
  message(STATUS "fccmesh: broker tests: off (no mosquitto binary; Debian package mosquitto)")
  return()
endif()
fccmesh_test(broker SOURCES test_broker.c broker_harness.c ${CMAKE_SOURCE_DIR}/tests/daemon/harness.c
             LIBS fcc_client fcc_proto fcc_march fcc_grid PkgConfig::MOSQUITTO TIMEOUT 400)
target_compile_definitions(test_broker PRIVATE FCCMESH_MOSQUITTO_BIN_DEFAULT="${FCCMESH_MOSQUITTO_BIN}")
add_dependencies(test_broker fccmeshd fccmesh-cat)
