# Protocol tests: the codec, the client library against an in-process fake server, the
# committed fixtures; the fixture writer; the libFuzzer harness (FCCMESH_FUZZ, clang).
add_library(fcc_proto_samples STATIC sample_blocks.c proto_samples.c)
target_link_libraries(fcc_proto_samples PUBLIC fcc_proto fcc_mesh ${MATH_LIB})

fccmesh_test(proto_codec SOURCES test_proto_codec.c LIBS fcc_proto_samples fcc_proto TIMEOUT 120)
fccmesh_test(proto_diff SOURCES test_proto_diff.c LIBS fcc_proto_samples fcc_proto TIMEOUT 120)
fccmesh_test(proto_client SOURCES test_proto_client.c LIBS fcc_proto_samples fcc_client Threads::Threads TIMEOUT 120)

add_library(fcc_proto_fixtures STATIC fixtures.c)
target_link_libraries(fcc_proto_fixtures PUBLIC fcc_proto_samples fcc_tools)
add_executable(fccmesh-proto-fixtures fixtures_main.c)
target_link_libraries(fccmesh-proto-fixtures PRIVATE fcc_proto_fixtures)
fccmesh_test(proto_fixtures SOURCES test_proto_fixtures.c LIBS fcc_proto_fixtures TIMEOUT 120)

# The decoder fuzz harness, and a short run of it under ctest (ASan+UBSan in scripts/test).
if(FCCMESH_FUZZ AND CMAKE_C_COMPILER_ID MATCHES "Clang")
  add_executable(fuzz_proto_decoder fuzz_proto_decoder.c ${FCC_PROTO_SRCS} sample_blocks.c proto_samples.c)
  target_compile_options(fuzz_proto_decoder PRIVATE -fsanitize=fuzzer)
  target_link_options(fuzz_proto_decoder PRIVATE -fsanitize=fuzzer)
  target_link_libraries(fuzz_proto_decoder PRIVATE fcc_mesh fcc_grid ${FCCMESH_MESHOPT_LIB} PkgConfig::ZSTD ${MATH_LIB})
  file(MAKE_DIRECTORY ${CMAKE_CURRENT_BINARY_DIR}/fuzz-corpus)
  add_test(NAME proto_fuzz COMMAND fuzz_proto_decoder -max_total_time=20 -timeout=10 -rss_limit_mb=2048
           -print_final_stats=1 ${CMAKE_CURRENT_BINARY_DIR}/fuzz-corpus ${CMAKE_SOURCE_DIR}/tests/data/proto-corpus)
  fccmesh_timeout(_limit 120)
  set_tests_properties(proto_fuzz PROPERTIES TIMEOUT ${_limit})
endif()
