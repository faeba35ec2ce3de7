# Frame sources: the URI dispatcher, record/replay and the device backends.
# Optional device libraries (each AUTO/ON/OFF; AUTO = use it if pkg-config finds it):
#   FCCMESH_WITH_LIBCAMERA  libcamera (C++17 glue in libcamera_glue.cpp) -> FCCMESH_HAVE_LIBCAMERA
#   FCCMESH_WITH_LIBUSB     libusb-1.0 (the Kinect v1 backend)         -> FCCMESH_HAVE_LIBUSB
# Without one, its backend still registers and answers open() with "not built in".
set(FCCMESH_WITH_LIBCAMERA AUTO CACHE STRING "Build the libcamera backend (AUTO, ON, OFF)")
set_property(CACHE FCCMESH_WITH_LIBCAMERA PROPERTY STRINGS AUTO ON OFF)
set(FCCMESH_WITH_LIBUSB AUTO CACHE STRING "Build the libusb Kinect backend (AUTO, ON, OFF)")
set_property(CACHE FCCMESH_WITH_LIBUSB PROPERTY STRINGS AUTO ON OFF)

file(GLOB _drv_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.c)
add_library(fcc_drivers STATIC ${_drv_srcs})
pkg_check_modules(PNG REQUIRED IMPORTED_TARGET libpng)   # tum: depth PNGs
target_link_libraries(fcc_drivers PUBLIC fcc_base fcc_sim fcc_grid PkgConfig::ZSTD PkgConfig::PNG Threads::Threads ${MATH_LIB})

# fccmesh_optional_pkg(OPTION MODULE PREFIX): pkg_check_modules honouring AUTO/ON/OFF.
macro(fccmesh_optional_pkg opt module prefix)
  set(${prefix}_USE OFF)
  if(NOT ${opt} STREQUAL "OFF")
    pkg_check_modules(${prefix} IMPORTED_TARGET ${module})
    if(${prefix}_FOUND)
      set(${prefix}_USE ON)
    elseif(${opt} STREQUAL "ON")
      message(FATAL_ERROR "${opt}=ON but pkg-config cannot find ${module}")
    endif()
  endif()
  message(STATUS "fccmesh: ${module} backend: ${${prefix}_USE} (${opt}=${${opt}})")
  set(FCCMESH_${prefix}_USED ${${prefix}_USE} CACHE INTERNAL "whether the ${module} backend is built")
endmacro()

fccmesh_optional_pkg(FCCMESH_WITH_LIBUSB libusb-1.0 LIBUSB)
if(LIBUSB_USE)
  target_link_libraries(fcc_drivers PUBLIC PkgConfig::LIBUSB)
  target_compile_definitions(fcc_drivers PUBLIC FCCMESH_HAVE_LIBUSB=1)
endif()

fccmesh_optional_pkg(FCCMESH_WITH_LIBCAMERA libcamera LIBCAMERA)
if(LIBCAMERA_USE)
  enable_language(CXX)
  set(CMAKE_CXX_STANDARD 17)
  set(CMAKE_CXX_STANDARD_REQUIRED ON)
  set(CMAKE_CXX_EXTENSIONS OFF)
  target_sources(fcc_drivers PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/libcamera_glue.cpp)
  target_link_libraries(fcc_drivers PUBLIC PkgConfig::LIBCAMERA)
  target_compile_definitions(fcc_drivers PUBLIC FCCMESH_HAVE_LIBCAMERA=1)
  # the static library holds C++ objects: link its users with the C++ runtime
  set_target_properties(fcc_drivers PROPERTIES LINKER_LANGUAGE CXX)
  target_link_libraries(fcc_drivers PUBLIC stdc++)
endif()
