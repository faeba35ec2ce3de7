/* Shared helpers of the fcc marching tests: digitise a shape under a transform, march it,
 * and a small deterministic random generator. */
#ifndef FCCMESH_TESTS_FCC_TEST_UTIL_H
#define FCCMESH_TESTS_FCC_TEST_UTIL_H
#include <math.h>
#include <stdlib.h>
#include "march/extractor.h"
#include "mesh/mesh_topology.h"
#include "sim/shape.h"

static inline double rnd01(uint64_t *s)
{
    *s = *s * UINT64_C(6364136223846793005) + UINT64_C(1442695040888963407);
    return (double)(*s >> 11) / 9007199254740992.0;
}

static inline int sanitized(void)
{
    const char *e = getenv("FCCMESH_SANITIZED");
    return e && *e == '1';
}

/* Grid with the given transform holding shape sh (world coordinates), digitised over the
 * lattice box covering the world ball of radius ext around sh->c. */
static inline grid_t *digitised(const lattice_xf *xf, const shape *sh, double ext, long long *objects)
{
    grid_t *g = grid_new(LATTICE_FCC, xf);
    double p[3];
    xf_to_lattice(xf, sh->c, p);
    double e = ext / xf->s + 3;
    int lo[3], hi[3];
    for (int a = 0; a < 3; a++) {
        lo[a] = (int)floor(p[a] - e);
        hi[a] = (int)ceil(p[a] + e) + 1;
    }
    long long n = shape_digitise(g, sh, lo, hi, 0, NULL);
    if (objects)
        *objects = n;
    return g;
}
#endif
