fccmesh_test(grid_file SOURCES test_grid_file.c LIBS fcc_grid TIMEOUT 120)
