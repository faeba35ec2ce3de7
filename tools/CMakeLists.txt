# Command-line tools. Code shared by several tools goes into fcc_tools (list its .c files
# here); each tool is one fccmesh_tool() line and lands in build/bin/.
add_library(fcc_tools STATIC mesh_export.c)
target_link_libraries(fcc_tools PUBLIC fcc_base fcc_mesh fcc_grid ${MATH_LIB})

# fccmesh_tool(NAME SOURCES a.c ... [LIBS x y]): an executable linked with fcc_tools.
function(fccmesh_tool name)
  cmake_parse_arguments(T "" "" "SOURCES;LIBS" ${ARGN})
  add_executable(${name} ${T_SOURCES})
  target_link_libraries(${name} PRIVATE fcc_tools ${T_LIBS} ${MATH_LIB})
endfunction()

fccmesh_tool(fccmesh-extract SOURCES fccmesh-extract.c LIBS fcc_march fcc_sim)
fccmesh_tool(fccmesh-source SOURCES fccmesh-source.c LIBS fcc_drivers)
fccmesh_tool(fccmesh-cat SOURCES fccmesh-cat.c LIBS fcc_client)
fccmesh_tool(fccmesh-pose SOURCES fccmesh-pose.c LIBS fcc_client fcc_drivers)
