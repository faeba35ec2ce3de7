fccmesh_test(grid_store SOURCES test_grid_store.c LIBS fcc_grid)
# the pool against a plain loop; occupancy against the table of docs/depth-fusion.md
fccmesh_test(task_pool SOURCES test_task_pool.c LIBS fcc_grid Threads::Threads TIMEOUT 120)
fccmesh_test(grid_occupancy SOURCES test_occupancy.c LIBS fcc_grid TIMEOUT 120)
