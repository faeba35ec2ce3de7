# Device backends tested through their seams (no V4L2, USB or camera on the CI machines).
# Each test compiles the backend files it exercises (plus frame.c), not all of fcc_drivers.
set(_drv ${CMAKE_SOURCE_DIR}/drivers)
fccmesh_test(drivers_v4l2 SOURCES test_v4l2.c fake_v4l2.c ${_drv}/v4l2.c ${_drv}/v4l2_sys.c ${_drv}/frame.c
             TIMEOUT 60)
target_include_directories(test_drivers_v4l2 PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
fccmesh_test(drivers_kinect_stream SOURCES test_kinect_stream.c ${_drv}/kinect_stream.c TIMEOUT 60)
