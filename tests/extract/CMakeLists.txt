fccmesh_test(grid_file SOURCES test_grid_file.c LIBS fcc_grid TIMEOUT 120)
fccmesh_test(mesh_export SOURCES test_mesh_export.c LIBS fcc_tools)
fccmesh_test(extract_cli SOURCES test_extract_cli.c LIBS fcc_march fcc_grid TIMEOUT 300)
add_dependencies(test_extract_cli fccmesh-extract)
