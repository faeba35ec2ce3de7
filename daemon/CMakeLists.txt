# fccmeshd: fcc_daemon holds everything but main.c (so tests and the e2e bench link it).
file(GLOB _daemon_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.c)
list(REMOVE_ITEM _daemon_srcs ${CMAKE_CURRENT_SOURCE_DIR}/main.c)
add_library(fcc_daemon STATIC ${_daemon_srcs})
target_link_libraries(fcc_daemon PUBLIC fcc_base fcc_proto fcc_drivers fcc_march fcc_grid Threads::Threads ${MATH_LIB})
# issue 16: --publish (broker_pub.c) with libmosquitto when proto/ found it
if(FCCMESH_MOSQUITTO_USED)
  target_link_libraries(fcc_daemon PUBLIC PkgConfig::MOSQUITTO)
  target_compile_definitions(fcc_daemon PRIVATE FCCMESH_HAVE_MOSQUITTO=1)
endif()
# --http: the browser viewer's bridge (web_bridge.c, web_viewer.c) uses libwebsockets; the
# viewer bundle is built into ${CMAKE_BINARY_DIR}/viewer by web/CMakeLists.txt.
include(GNUInstallDirs)
pkg_check_modules(LWS REQUIRED IMPORTED_TARGET libwebsockets)
target_link_libraries(fcc_daemon PUBLIC PkgConfig::LWS)
target_compile_definitions(fcc_daemon PRIVATE FCCMESH_WEB_BUILD_DIR="${CMAKE_BINARY_DIR}/viewer"
                           FCCMESH_WEB_INSTALL_DIR="${CMAKE_INSTALL_FULL_DATADIR}/fccmesh/web")

add_executable(fccmeshd main.c)
target_link_libraries(fccmeshd PRIVATE fcc_daemon)
# sd_notify readiness where libsystemd is available (Debian libsystemd-dev); harmless without systemd.
pkg_check_modules(SYSTEMD QUIET IMPORTED_TARGET libsystemd)
if(SYSTEMD_FOUND)
  target_compile_definitions(fccmeshd PRIVATE FCCMESH_HAVE_SYSTEMD=1)
  target_link_libraries(fccmeshd PRIVATE PkgConfig::SYSTEMD)
endif()
