/* Sample messages of every type for the protocol tests and the fixture writer, and a
 * field-by-field comparison of decoded messages. */
#ifndef FCCMESH_TESTS_PROTO_SAMPLES_H
#define FCCMESH_TESTS_PROTO_SAMPLES_H
#include <stdbool.h>
#include "proto/proto.h"
#include "tests/proto/sample_blocks.h"

/* The sample surfaces: small sphere (den 2), torus (den 4), a one-block sphere with > 256
 * vertices and 2-byte coordinates (den 840), a sphere at negative coordinates (den 8). */
#define SAMPLE_SPEC_COUNT 4
extern const sample_spec SAMPLE_SPECS[SAMPLE_SPEC_COUNT];

/* A sample message of `type` (blocks from SAMPLE_SPECS[variant % count]); free with
 * proto_msg_free. 0 or -1. */
int sample_message(int type, int variant, proto_msg *m);
bool msg_equal(const proto_msg *a, const proto_msg *b);

#endif
