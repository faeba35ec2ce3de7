file(GLOB _sim_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.c)
add_library(fcc_sim STATIC ${_sim_srcs})
target_link_libraries(fcc_sim PUBLIC fcc_grid ${MATH_LIB})
