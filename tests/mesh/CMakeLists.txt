fccmesh_test(mesh_canonical SOURCES test_mesh.c LIBS fcc_mesh fcc_grid)
fccmesh_test(mesh_surface SOURCES test_mesh_surface.c LIBS fcc_mesh fcc_grid)
