# march/: the extractor registry (extractor.h, extractors.c), the full march and the
# incremental mesher, with the two extractor families in fcc/ and cubic/. One library: the
# registry names every family's extractor and the families use the registry's scratch and
# box helpers, so the sub-folders are not libraries of their own.
file(GLOB _march_srcs CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.c
     ${CMAKE_CURRENT_SOURCE_DIR}/fcc/*.c ${CMAKE_CURRENT_SOURCE_DIR}/cubic/*.c)
add_library(fcc_march STATIC ${_march_srcs})
target_link_libraries(fcc_march PUBLIC fcc_base fcc_mesh fcc_grid ${MATH_LIB})
