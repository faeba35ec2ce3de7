# Frame sources: the URI dispatcher, record/replay and the device backends.
file(GLOB _drv_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.c)
add_library(fcc_drivers STATIC ${_drv_srcs})
target_link_libraries(fcc_drivers PUBLIC fcc_sim fcc_grid PkgConfig::ZSTD Threads::Threads ${MATH_LIB})
