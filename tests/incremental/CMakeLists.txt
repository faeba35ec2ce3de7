fccmesh_test(incremental SOURCES test_incremental.c faces_extractor.c LIBS fcc_march fcc_grid TIMEOUT 600)
fccmesh_test(sharp_reach SOURCES test_sharp_reach.c LIBS fcc_march fcc_grid TIMEOUT 300)
