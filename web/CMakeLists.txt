# The browser viewer: `npm ci` (when package-lock.json changed) and an esbuild bundle into
# ${CMAKE_BINARY_DIR}/viewer, which fccmeshd --http serves (and `make install` installs into
# share/fccmesh/web). Needs node and npm (scripts/bootstrap installs them); without them the
# viewer is skipped with a message and the browser tests are not registered.
find_program(NODE_EXECUTABLE NAMES node nodejs)
find_program(NPM_EXECUTABLE npm)
if(NOT NODE_EXECUTABLE OR NOT NPM_EXECUTABLE)
  message(STATUS "web viewer: node/npm not found, not building it (run scripts/bootstrap)")
  return()
endif()
set(FCCMESH_WEB_DIR ${CMAKE_BINARY_DIR}/viewer CACHE INTERNAL "bundled viewer")
set(_web ${CMAKE_CURRENT_SOURCE_DIR})
set(_npm_stamp ${CMAKE_CURRENT_BINARY_DIR}/npm-ci.stamp)
add_custom_command(OUTPUT ${_npm_stamp}
  COMMAND ${NPM_EXECUTABLE} ci --no-audit --no-fund --loglevel=error
  COMMAND ${CMAKE_COMMAND} -E touch ${_npm_stamp}
  WORKING_DIRECTORY ${_web}
  DEPENDS ${_web}/package.json ${_web}/package-lock.json
  COMMENT "web: npm ci")
file(GLOB _web_srcs CONFIGURE_DEPENDS ${_web}/src/*)
add_custom_command(OUTPUT ${FCCMESH_WEB_DIR}/viewer.js ${FCCMESH_WEB_DIR}/index.html
  COMMAND ${NODE_EXECUTABLE} ${_web}/build.mjs ${FCCMESH_WEB_DIR}
  WORKING_DIRECTORY ${_web}
  DEPENDS ${_npm_stamp} ${_web}/build.mjs ${_web_srcs}
  COMMENT "web: bundling the viewer (three.js, esbuild)")
add_custom_target(web ALL DEPENDS ${FCCMESH_WEB_DIR}/viewer.js ${FCCMESH_WEB_DIR}/index.html)
include(GNUInstallDirs)
install(DIRECTORY ${FCCMESH_WEB_DIR}/ DESTINATION ${CMAKE_INSTALL_DATADIR}/fccmesh/web)
