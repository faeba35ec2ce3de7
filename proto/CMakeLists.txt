# proto/: the wire codec (fcc_proto, static) and the client library libfccmesh (shared +
# static), its installed headers and pkg-config file.
find_package(meshoptimizer QUIET CONFIG)
if(TARGET meshoptimizer::meshoptimizer)
  set(FCCMESH_MESHOPT_LIB meshoptimizer::meshoptimizer)
else()
  find_library(FCCMESH_MESHOPT_LIB meshoptimizer REQUIRED)
endif()

set(FCC_PROTO_SRCS
  ${CMAKE_CURRENT_SOURCE_DIR}/proto_wire.c
  ${CMAKE_CURRENT_SOURCE_DIR}/proto_block.c
  ${CMAKE_CURRENT_SOURCE_DIR}/proto_msg.c
  ${CMAKE_CURRENT_SOURCE_DIR}/proto_stream.c
  CACHE INTERNAL "codec sources (also compiled into the fuzz harness)")
add_library(fcc_proto STATIC ${FCC_PROTO_SRCS})
target_link_libraries(fcc_proto PUBLIC fcc_march ${FCCMESH_MESHOPT_LIB} PkgConfig::ZSTD ${MATH_LIB})
