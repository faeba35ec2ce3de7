fccmesh_test(sources_slices SOURCES test_slices.c LIBS fcc_drivers fcc_grid fcc_sim)
