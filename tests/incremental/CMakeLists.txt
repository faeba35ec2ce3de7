fccmesh_test(incremental SOURCES test_incremental.c faces_extractor.c LIBS fcc_march fcc_grid TIMEOUT 600)
