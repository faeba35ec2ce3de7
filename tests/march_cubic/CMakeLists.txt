# three parts, each well inside its limit under ASan (rest: every test not named before)
fccmesh_test(march_cubic SOURCES test_march_cubic.c LIBS fcc_march fcc_sim fcc_grid TIMEOUT 120
             PARTS tables=test_tables_close_exhaustive volumes=test_random_volumes,test_reach
                   rest=-test_tables_close_exhaustive,test_random_volumes,test_reach)
fccmesh_test(sharp_poses SOURCES test_sharp_poses.c LIBS fcc_march fcc_grid TIMEOUT 120)
fccmesh_test(sharp_reference SOURCES test_sharp_reference.c LIBS fcc_march fcc_grid TIMEOUT 120)
