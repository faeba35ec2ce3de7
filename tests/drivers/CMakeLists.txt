# Device backends tested through their seams (no V4L2, USB or camera on the CI machines).
# Each test compiles the backend files it exercises (plus fcc_base), not all of fcc_drivers.
set(_drv ${CMAKE_SOURCE_DIR}/drivers)
fccmesh_test(drivers_v4l2 SOURCES test_v4l2.c fake_v4l2.c ${_drv}/v4l2.c ${_drv}/v4l2_sys.c ${_drv}/source_args.c
             LIBS fcc_base TIMEOUT 60)
target_include_directories(test_drivers_v4l2 PRIVATE ${CMAKE_CURRENT_SOURCE_DIR})
fccmesh_test(drivers_kinect_stream SOURCES test_kinect_stream.c ${_drv}/kinect_stream.c TIMEOUT 60)
# usb:kinect end to end through libusb against a umockdev testbed (re-executes under umockdev-wrapper)
if(FCCMESH_LIBUSB_USED)
  pkg_check_modules(LIBUSB REQUIRED IMPORTED_TARGET libusb-1.0)
  pkg_check_modules(UMOCKDEV IMPORTED_TARGET umockdev-1.0)
  find_program(UMOCKDEV_WRAPPER umockdev-wrapper)
  if(UMOCKDEV_FOUND AND UMOCKDEV_WRAPPER)
    fccmesh_test(drivers_kinect_usb SOURCES test_kinect_usb.c ${_drv}/kinect_usb.c ${_drv}/kinect_stream.c ${_drv}/source_args.c
                 LIBS fcc_base PkgConfig::LIBUSB PkgConfig::UMOCKDEV Threads::Threads TIMEOUT 120)
    target_compile_definitions(test_drivers_kinect_usb PRIVATE FCCMESH_HAVE_LIBUSB=1)
  else()
    message(STATUS "fccmesh: umockdev not found; drivers_kinect_usb test not built")
  endif()
endif()
# libcamera without a camera: the real CameraManager (or the "not built in" answer, drivers/source.c);
# it links the whole fcc_drivers, which carries FCCMESH_HAVE_LIBCAMERA and the glue when built.
fccmesh_test(drivers_libcamera SOURCES test_libcamera.c LIBS fcc_drivers TIMEOUT 60)
if(FCCMESH_LIBCAMERA_USED)
  enable_language(CXX) # language settings are per directory: drivers/ enabled it for itself
  set_target_properties(test_drivers_libcamera PROPERTIES LINKER_LANGUAGE CXX)
endif()
