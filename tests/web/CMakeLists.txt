# The browser viewer's tests: the WebSocket bridge (C, cmocka), the JS decoder against the
# proto fixtures (node --test) and the viewer in headless Chromium against a real fccmeshd.
pkg_check_modules(LWS IMPORTED_TARGET libwebsockets)
if(LWS_FOUND)
  fccmesh_test(web_bridge SOURCES test_web_bridge.c ${CMAKE_SOURCE_DIR}/daemon/web_bridge.c
               LIBS PkgConfig::LWS Threads::Threads TIMEOUT 60)
endif()

# The viewer in headless Debian Chromium against a real fccmeshd --http (skips with 77 only when
# /usr/bin/chromium is absent; scripts/bootstrap installs it).
if(FCCMESH_WEB_DIR AND TARGET fccmeshd AND NODE_EXECUTABLE)
  add_test(NAME web_viewer_chromium
    COMMAND ${NODE_EXECUTABLE} ${CMAKE_SOURCE_DIR}/web/test/viewer_chromium.mjs
            --daemon $<TARGET_FILE:fccmeshd> --web-root ${FCCMESH_WEB_DIR}
    WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}/web)
  set_tests_properties(web_viewer_chromium PROPERTIES TIMEOUT 120 SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
endif()

# The JS decoder against the same fixtures as the C codec (node's built-in test runner).
if(NODE_EXECUTABLE AND FCCMESH_WEB_DIR)
  add_test(NAME web_decoder
    COMMAND ${NODE_EXECUTABLE} --test ${CMAKE_SOURCE_DIR}/web/test/decoder.test.mjs
    WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}/web)
  set_tests_properties(web_decoder PROPERTIES TIMEOUT 120
    ENVIRONMENT "FCCMESH_SOURCE_DIR=${CMAKE_SOURCE_DIR}")
endif()
