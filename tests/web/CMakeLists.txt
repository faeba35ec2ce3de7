# The browser viewer's tests: the WebSocket bridge (C, cmocka), the JS decoder against the
# proto fixtures (node --test) and the viewer in headless Chromium against a real fccmeshd.
pkg_check_modules(LWS IMPORTED_TARGET libwebsockets)
if(LWS_FOUND)
  fccmesh_test(web_bridge SOURCES test_web_bridge.c ${CMAKE_SOURCE_DIR}/daemon/web_bridge.c
               LIBS PkgConfig::LWS Threads::Threads TIMEOUT 60)
endif()
