fccmesh_test(sources_record SOURCES test_record.c LIBS fcc_drivers fcc_grid fcc_sim)
fccmesh_test(sources_slices SOURCES test_slices.c LIBS fcc_drivers fcc_grid fcc_sim)
fccmesh_test(sources_sim SOURCES test_sim_source.c LIBS fcc_drivers fcc_grid fcc_sim)
fccmesh_test(sources_sim_paths SOURCES test_sim_paths.c LIBS fcc_drivers fcc_grid fcc_sim)
fccmesh_test(sources_sim_real SOURCES test_sim_real.c LIBS fcc_drivers fcc_grid fcc_sim)
fccmesh_test(sources_sim_floor SOURCES test_sim_floor.c LIBS fcc_drivers fcc_grid fcc_sim)
fccmesh_test(sources_depth SOURCES test_depth.c LIBS fcc_drivers fcc_march fcc_grid fcc_sim)
fccmesh_test(sources_depth_hold SOURCES test_depth_hold.c LIBS fcc_drivers fcc_march fcc_grid fcc_sim)
# regenerates tests/data/depth_ramp.fccrec (not run by the tests; built so it keeps compiling)
add_executable(gen_replay_data gen_replay_data.c)
target_link_libraries(gen_replay_data PRIVATE PkgConfig::ZSTD)

# libFuzzer harness of the recording reader (FCCMESH_FUZZ=ON with clang): its own instrumented
# copy of the reader; the ctest runs it ~10 s over the committed seeds (tests/data/rec-corpus).
if(FCCMESH_FUZZ AND CMAKE_C_COMPILER_ID MATCHES "Clang")
  add_executable(fuzz_recording fuzz_recording.c ${CMAKE_SOURCE_DIR}/drivers/record.c ${CMAKE_SOURCE_DIR}/base/frame.c
                 ${CMAKE_SOURCE_DIR}/base/err.c)
  target_compile_options(fuzz_recording PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_recording PRIVATE -fsanitize=fuzzer)
  target_link_libraries(fuzz_recording PRIVATE PkgConfig::ZSTD ${MATH_LIB})
  set(_rec_work ${CMAKE_CURRENT_BINARY_DIR}/rec-corpus-work)
  file(MAKE_DIRECTORY ${_rec_work})
  add_test(NAME fuzz_recording
           COMMAND fuzz_recording -max_total_time=10 -timeout=10 -rss_limit_mb=2048 -print_final_stats=1
                   -artifact_prefix=${CMAKE_CURRENT_BINARY_DIR}/fuzz-recording- ${_rec_work}
                   ${CMAKE_SOURCE_DIR}/tests/data/rec-corpus)
  fccmesh_timeout(_limit 120)
  set_tests_properties(fuzz_recording PROPERTIES TIMEOUT ${_limit})
endif()
fccmesh_test(sources_surface SOURCES test_surface.c LIBS fcc_drivers fcc_march fcc_grid fcc_sim)
fccmesh_test(sources_edge_filter SOURCES test_edge_filter.c LIBS fcc_drivers fcc_march fcc_grid fcc_sim)
fccmesh_test(sources_closure_hull SOURCES test_closure_hull.c LIBS fcc_drivers fcc_march fcc_grid fcc_sim)
