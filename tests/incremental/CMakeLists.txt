fccmesh_test(incremental SOURCES test_incremental.c faces_extractor.c LIBS fcc_march fcc_grid TIMEOUT 600)
# one ctest test per context, each well inside its limit under ASan (rest: the split context and
# any test added later)
fccmesh_test(sharp_reach SOURCES test_sharp_reach.c LIBS fcc_march fcc_grid TIMEOUT 300
             PARTS random=test_sharp_random_contexts chain=test_sharp_chain
                   rest=-test_sharp_random_contexts,test_sharp_chain)
