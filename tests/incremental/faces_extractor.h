/* A tiny independent extractor for tests: the cuberille surface of a cubic grid (a square
 * face, as two triangles, between every occupied voxel and its empty 6-neighbour). Reach 1. */
#ifndef FCCMESH_TESTS_FACES_EXTRACTOR_H
#define FCCMESH_TESTS_FACES_EXTRACTOR_H
#include "march/extractor.h"
extern const extractor TEST_EXTRACTOR_FACES;
#endif
