fccmesh_test(sources_slices SOURCES test_slices.c LIBS fcc_drivers fcc_grid fcc_sim)
fccmesh_test(sources_sim SOURCES test_sim_source.c LIBS fcc_drivers fcc_grid fcc_sim)
fccmesh_test(sources_depth SOURCES test_depth.c LIBS fcc_drivers fcc_march fcc_grid fcc_sim)
