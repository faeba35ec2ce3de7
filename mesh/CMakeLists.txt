# mesh/: mesh types and canonical meshes, topology checks, radix sorts and the block-mesh
# store with its deltas. Below march/ (the extractors produce these meshes) and below proto/
# (the wire carries them); depends on grid/ headers only.
file(GLOB _mesh_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.c)
add_library(fcc_mesh STATIC ${_mesh_srcs})
target_link_libraries(fcc_mesh PUBLIC fcc_grid ${MATH_LIB})
