/* The protocol fixture set: byte streams written by the C encoder (valid ones of every type
 * and coding, and malformed ones), each with what it decodes to or the error it must give.
 * Written to tests/data/proto-fixtures/ by `fccmesh-proto-fixtures DIR` as NAME.bin plus
 * NAME.json, and an index.json listing them; the browser viewer's JS decoder runs the same set. */
#ifndef FCCMESH_TESTS_PROTO_FIXTURES_H
#define FCCMESH_TESTS_PROTO_FIXTURES_H
#include "proto/proto.h"

typedef struct fixture {
    char name[64];
    proto_buf bytes;       /* the stream */
    int error;             /* 0, or the proto_err (positive) decoding must end with */
    proto_msg *msgs;       /* the messages decoded before the end / the error */
    int nmsgs;
    int world;             /* JSON also lists "world": each block vertex's world position under the
                            * first message's WELCOME transform, as binary32 x, y, z then binary64
                            * x, y, z bit patterns (hex) */
} fixture;

typedef struct fixture_set { fixture *f; int n; } fixture_set;

int fixtures_build(fixture_set *s);           /* 0 or -1 */
void fixtures_free(fixture_set *s);
/* JSON description of one fixture (malloc'd string). */
char *fixture_json(const fixture *f);
/* Write every NAME.bin, NAME.json and index.json into dir. 0 or -1. */
int fixtures_write(const fixture_set *s, const char *dir);

#endif
