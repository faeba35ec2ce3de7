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
  fccmesh_timeout(_limit 120)
  set_tests_properties(web_viewer_chromium PROPERTIES TIMEOUT ${_limit} SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
  # a partial depth scan, misses as no evidence: measured and fill records, the fill toggle
  add_test(NAME web_viewer_fill_chromium
    COMMAND ${NODE_EXECUTABLE} ${CMAKE_SOURCE_DIR}/web/test/viewer_chromium.mjs
            --daemon $<TARGET_FILE:fccmeshd> --web-root ${FCCMESH_WEB_DIR} --expect-fill 1
            --source sim:scene=ball,mode=depth,path=orbit,orbit=12,orbit_height=0.4,frames=12,dropout=0.001,width=160,height=120,fps=0
    WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}/web)
  fccmesh_timeout(_limit 120)
  set_tests_properties(web_viewer_fill_chromium PROPERTIES TIMEOUT ${_limit} SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
endif()

# The viewer reading a real mosquitto's WebSocket listener (?mqtt=ws://...) fed by fccmeshd
# --publish (issue 16): only with MQTT support and the mosquitto binary (skips with 77 without
# chromium).
find_program(FCCMESH_MOSQUITTO_BIN mosquitto PATHS /usr/sbin /usr/local/sbin)
if(FCCMESH_WEB_DIR AND TARGET fccmeshd AND TARGET fccmesh-cat AND NODE_EXECUTABLE AND FCCMESH_MOSQUITTO_USED
   AND FCCMESH_MOSQUITTO_BIN)
  add_test(NAME web_viewer_broker_chromium
    COMMAND ${NODE_EXECUTABLE} ${CMAKE_SOURCE_DIR}/web/test/viewer_broker_chromium.mjs
            --daemon $<TARGET_FILE:fccmeshd> --cat $<TARGET_FILE:fccmesh-cat> --web-root ${FCCMESH_WEB_DIR}
            --mosquitto ${FCCMESH_MOSQUITTO_BIN}
    WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}/web)
  fccmesh_timeout(_limit 180)
  set_tests_properties(web_viewer_broker_chromium PROPERTIES TIMEOUT ${_limit} SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
endif()

# The JS decoder against the same fixtures as the C codec (node's built-in test runner).
if(NODE_EXECUTABLE AND FCCMESH_WEB_DIR)
  add_test(NAME web_decoder
    COMMAND ${NODE_EXECUTABLE} --test ${CMAKE_SOURCE_DIR}/web/test/decoder.test.mjs
    WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}/web)
  fccmesh_timeout(_limit 120)
  set_tests_properties(web_decoder PROPERTIES TIMEOUT ${_limit}
    ENVIRONMENT "FCCMESH_SOURCE_DIR=${CMAKE_SOURCE_DIR}")
  # the viewer's broker session (?mqtt=) against a fake MQTT client, records from the same fixtures
  add_test(NAME web_broker_session
    COMMAND ${NODE_EXECUTABLE} --test ${CMAKE_SOURCE_DIR}/web/test/broker.test.mjs
    WORKING_DIRECTORY ${CMAKE_SOURCE_DIR}/web)
  fccmesh_timeout(_limit 60)
  set_tests_properties(web_broker_session PROPERTIES TIMEOUT ${_limit}
    ENVIRONMENT "FCCMESH_SOURCE_DIR=${CMAKE_SOURCE_DIR}")
endif()
