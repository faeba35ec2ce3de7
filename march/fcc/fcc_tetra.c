/* tetra: the Delaunay tetrahedra plus every octahedron split into four tetrahedra around its
 * z diagonal (paper section 3.2, Fig. 5); tables in march/fcc/fcc_cases.c. */
#include "march/fcc/fcc_weld.h"

static int march(const grid_t *g, const int lo[3], const int hi[3], tri_soup *out, march_stats *st)
{
    return fcc_march_box(g, lo, hi, FCC_METHOD_TETRA, out, st);
}

static int mesh_m(const grid_t *g, const int lo[3], const int hi[3], march_scratch *sc, mesh *out, march_stats *st)
{
    return fcc_march_box_mesh(g, lo, hi, FCC_METHOD_TETRA, sc, out, st);
}

static int canon_m(const grid_t *g, const int lo[3], const int hi[3], march_scratch *sc, mesh *out, march_stats *st)
{
    return fcc_march_box_canonical(g, lo, hi, FCC_METHOD_TETRA, sc, out, st);
}

const extractor EXTRACTOR_TETRA = {"tetra", LATTICE_FCC, 1,
                                   "fcc tetrahedra only: octahedra split around the z diagonal (paper 3.2)", march, mesh_m, canon_m};
