fccmesh_test(grid_file SOURCES test_grid_file.c LIBS fcc_grid TIMEOUT 120)
fccmesh_test(mesh_export SOURCES test_mesh_export.c LIBS fcc_tools)
fccmesh_test(extract_cli SOURCES test_extract_cli.c LIBS fcc_march fcc_grid TIMEOUT 300)
add_dependencies(test_extract_cli fccmesh-extract)

# libFuzzer harness of the grid-file decoder: FCCMESH_FUZZ=ON with clang. It compiles its own
# instrumented copy of the grid sources; the ctest runs it ~10 s over the committed seeds.
if(FCCMESH_FUZZ AND CMAKE_C_COMPILER_ID MATCHES "Clang")
  pkg_check_modules(FUZZ_XXHASH REQUIRED IMPORTED_TARGET libxxhash)
  add_executable(fuzz_grid_file fuzz_grid_file.c ${CMAKE_SOURCE_DIR}/grid/grid_file.c ${CMAKE_SOURCE_DIR}/grid/grid_meta.c
                 ${CMAKE_SOURCE_DIR}/base/atomic_file.c ${CMAKE_SOURCE_DIR}/base/err.c ${CMAKE_SOURCE_DIR}/grid/grid.c ${CMAKE_SOURCE_DIR}/grid/closure_hull.c ${CMAKE_SOURCE_DIR}/grid/lattice.c)
  target_compile_options(fuzz_grid_file PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_grid_file PRIVATE -fsanitize=fuzzer)
  target_link_libraries(fuzz_grid_file PRIVATE PkgConfig::ZSTD PkgConfig::FUZZ_XXHASH ${MATH_LIB})
  set(_fuzz_work ${CMAKE_CURRENT_BINARY_DIR}/grid-corpus-work)
  file(MAKE_DIRECTORY ${_fuzz_work})
  add_test(NAME fuzz_grid_file
           COMMAND fuzz_grid_file -max_total_time=10 -timeout=10 -rss_limit_mb=2048 -print_final_stats=1
                   -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/fuzz-grid-file- ${_fuzz_work}
                   ${CMAKE_SOURCE_DIR}/tests/data/grid-corpus)
  fccmesh_timeout(_limit 120)
  set_tests_properties(fuzz_grid_file PROPERTIES TIMEOUT ${_limit})
endif()
