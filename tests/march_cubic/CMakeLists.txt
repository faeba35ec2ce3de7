fccmesh_test(march_cubic SOURCES test_march_cubic.c LIBS fcc_march fcc_sim fcc_grid TIMEOUT 120)
fccmesh_test(sharp_poses SOURCES test_sharp_poses.c LIBS fcc_march fcc_grid TIMEOUT 120)
fccmesh_test(sharp_reference SOURCES test_sharp_reference.c LIBS fcc_march fcc_grid TIMEOUT 120)
