file(GLOB _grid_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.c)
add_library(fcc_grid STATIC ${_grid_srcs})
target_link_libraries(fcc_grid PUBLIC ${MATH_LIB} PkgConfig::ZSTD)
