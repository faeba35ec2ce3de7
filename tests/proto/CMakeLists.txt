# Protocol tests: the codec, the client library against an in-process fake server, the
# committed fixtures; the fixture writer; the libFuzzer harness (FCCMESH_FUZZ, clang).
add_library(fcc_proto_samples STATIC sample_blocks.c proto_samples.c)
target_link_libraries(fcc_proto_samples PUBLIC fcc_proto fcc_march ${MATH_LIB})

fccmesh_test(proto_codec SOURCES test_proto_codec.c LIBS fcc_proto_samples fcc_proto TIMEOUT 120)
fccmesh_test(proto_client SOURCES test_proto_client.c LIBS fcc_proto_samples fcc_client Threads::Threads TIMEOUT 120)

add_library(fcc_proto_fixtures STATIC fixtures.c)
target_link_libraries(fcc_proto_fixtures PUBLIC fcc_proto_samples)
add_executable(fccmesh-proto-fixtures fixtures_main.c)
target_link_libraries(fccmesh-proto-fixtures PRIVATE fcc_proto_fixtures)
fccmesh_test(proto_fixtures SOURCES test_proto_fixtures.c LIBS fcc_proto_fixtures TIMEOUT 120)
