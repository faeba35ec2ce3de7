# proto/: the wire codec (fcc_proto, static) and the client library libfccmesh (shared +
# static), its installed headers and pkg-config file.
# meshoptimizer (Debian libmeshoptimizer-dev): a C-callable header and a shared library.
find_library(FCCMESH_MESHOPT_LIB meshoptimizer REQUIRED)
find_path(FCCMESH_MESHOPT_INCLUDE meshoptimizer.h REQUIRED)

set(FCC_PROTO_SRCS
  ${CMAKE_CURRENT_SOURCE_DIR}/addr.c
  ${CMAKE_CURRENT_SOURCE_DIR}/proto_wire.c
  ${CMAKE_CURRENT_SOURCE_DIR}/proto_block.c
  ${CMAKE_CURRENT_SOURCE_DIR}/proto_msg.c
  ${CMAKE_CURRENT_SOURCE_DIR}/proto_stream.c
  ${CMAKE_CURRENT_SOURCE_DIR}/broker.c
  CACHE INTERNAL "codec sources (also compiled into the fuzz harness)")
add_library(fcc_proto STATIC ${FCC_PROTO_SRCS})
target_link_libraries(fcc_proto PUBLIC fcc_base fcc_mesh ${FCCMESH_MESHOPT_LIB} PkgConfig::ZSTD ${MATH_LIB} Threads::Threads)

# issue 16: MQTT through libmosquitto (Debian libmosquitto-dev), AUTO/ON/OFF like the other
# optional backends. Without it, fccmeshd --publish and mqtt:// client addresses answer
# "not built in". FCCMESH_MOSQUITTO_USED tells the daemon, tests and benches.
set(FCCMESH_WITH_MOSQUITTO AUTO CACHE STRING "MQTT broker support through libmosquitto (AUTO, ON, OFF)")
set_property(CACHE FCCMESH_WITH_MOSQUITTO PROPERTY STRINGS AUTO ON OFF)
set(_mosq OFF)
if(NOT FCCMESH_WITH_MOSQUITTO STREQUAL "OFF")
  pkg_check_modules(MOSQUITTO IMPORTED_TARGET GLOBAL libmosquitto)
  if(MOSQUITTO_FOUND)
    set(_mosq ON)
  elseif(FCCMESH_WITH_MOSQUITTO STREQUAL "ON")
    message(FATAL_ERROR "FCCMESH_WITH_MOSQUITTO=ON but pkg-config cannot find libmosquitto")
  endif()
endif()
message(STATUS "fccmesh: libmosquitto (MQTT): ${_mosq} (FCCMESH_WITH_MOSQUITTO=${FCCMESH_WITH_MOSQUITTO})")
set(FCCMESH_MOSQUITTO_USED ${_mosq} CACHE INTERNAL "whether MQTT support is built")
set(FCCMESH_PC_MOSQUITTO "")
if(_mosq)
  set(FCCMESH_PC_MOSQUITTO ", libmosquitto")
endif()

# fcc_client: the client library for in-tree users (fccmesh-cat, tests, benches).
add_library(fcc_client STATIC ${CMAKE_CURRENT_SOURCE_DIR}/client.c ${CMAKE_CURRENT_SOURCE_DIR}/client_mesh.c
            ${CMAKE_CURRENT_SOURCE_DIR}/client_mqtt.c)
target_link_libraries(fcc_client PUBLIC fcc_proto fcc_mesh)
if(_mosq)
  target_link_libraries(fcc_client PUBLIC PkgConfig::MOSQUITTO Threads::Threads)
  target_compile_definitions(fcc_client PRIVATE FCCMESH_HAVE_MOSQUITTO=1)
endif()

# libfccmesh: the codec, the client, and the mesh/store code it hands to users, compiled in
# so the library stands alone.
set(FCCMESH_LIB_SRCS ${FCC_PROTO_SRCS} ${CMAKE_CURRENT_SOURCE_DIR}/client.c ${CMAKE_CURRENT_SOURCE_DIR}/client_mesh.c
    ${CMAKE_CURRENT_SOURCE_DIR}/client_mqtt.c
    ${CMAKE_SOURCE_DIR}/mesh/mesh.c ${CMAKE_SOURCE_DIR}/mesh/radix_sort.c ${CMAKE_SOURCE_DIR}/mesh/delta.c
    ${CMAKE_SOURCE_DIR}/mesh/mesh_select.c ${CMAKE_SOURCE_DIR}/mesh/mesh_surface.c
    ${CMAKE_SOURCE_DIR}/base/err.c)
add_library(fccmesh_shared SHARED ${FCCMESH_LIB_SRCS})
add_library(fccmesh_static STATIC ${FCCMESH_LIB_SRCS})
foreach(t fccmesh_shared fccmesh_static)
  set_target_properties(${t} PROPERTIES OUTPUT_NAME fccmesh)
  target_link_libraries(${t} PRIVATE ${FCCMESH_MESHOPT_LIB} PkgConfig::ZSTD ${MATH_LIB} Threads::Threads)
  if(_mosq)
    target_link_libraries(${t} PRIVATE PkgConfig::MOSQUITTO Threads::Threads)
    target_compile_definitions(${t} PRIVATE FCCMESH_HAVE_MOSQUITTO=1)
  endif()
endforeach()
set_target_properties(fccmesh_shared PROPERTIES VERSION ${PROJECT_VERSION} SOVERSION ${PROJECT_VERSION_MAJOR})
if(NOT FCCMESH_SANITIZE)
  target_link_options(fccmesh_shared PRIVATE -Wl,--no-undefined
                      -Wl,--version-script=${CMAKE_CURRENT_SOURCE_DIR}/fccmesh.map)
  set_property(TARGET fccmesh_shared APPEND PROPERTY LINK_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/fccmesh.map)
endif()

include(GNUInstallDirs)
install(TARGETS fccmesh_shared fccmesh_static
        LIBRARY DESTINATION ${CMAKE_INSTALL_LIBDIR} ARCHIVE DESTINATION ${CMAKE_INSTALL_LIBDIR})
# one public header, self-contained: #include <fccmesh.h>
install(FILES fccmesh.h DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
# relocatable: the prefix is found from the .pc file's own place
file(RELATIVE_PATH FCCMESH_PC_UP "${CMAKE_INSTALL_FULL_LIBDIR}/pkgconfig" "${CMAKE_INSTALL_PREFIX}")
configure_file(fccmesh.pc.in ${CMAKE_CURRENT_BINARY_DIR}/fccmesh.pc @ONLY)
install(FILES ${CMAKE_CURRENT_BINARY_DIR}/fccmesh.pc DESTINATION ${CMAKE_INSTALL_LIBDIR}/pkgconfig)
