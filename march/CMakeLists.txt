file(GLOB _march_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.c)
add_library(fcc_march STATIC ${_march_srcs})
target_link_libraries(fcc_march PUBLIC fcc_base fcc_grid ${MATH_LIB})
