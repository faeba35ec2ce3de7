fccmesh_test(grid_store SOURCES test_grid_store.c LIBS fcc_grid)
