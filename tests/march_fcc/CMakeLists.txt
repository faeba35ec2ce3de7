fccmesh_test(fcc_cases SOURCES test_fcc_cases.c LIBS fcc_march)
fccmesh_test(fcc_topology SOURCES test_fcc_topology.c LIBS fcc_march fcc_sim)
fccmesh_test(fcc_blocks SOURCES test_fcc_blocks.c LIBS fcc_march fcc_sim)
fccmesh_test(fcc_table1 SOURCES test_fcc_table1.c LIBS fcc_march fcc_sim)
