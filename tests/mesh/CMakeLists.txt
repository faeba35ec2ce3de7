fccmesh_test(mesh_canonical SOURCES test_mesh.c LIBS fcc_mesh fcc_grid)
