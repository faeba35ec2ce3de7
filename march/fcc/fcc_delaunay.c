/* delaunay: the Delaunay cells of the fcc lattice, octahedra at odd points and regular
 * tetrahedra in unit cubes (paper section 3.1); tables in march/fcc/fcc_cases.c. */
#include "march/fcc/fcc_weld.h"

static int march(const grid_t *g, const int lo[3], const int hi[3], tri_soup *out, march_stats *st)
{
    return fcc_march_box(g, lo, hi, FCC_METHOD_DELAUNAY, out, st);
}

static int mesh_m(const grid_t *g, const int lo[3], const int hi[3], march_scratch *sc, mesh *out, march_stats *st)
{
    return fcc_march_box_mesh(g, lo, hi, FCC_METHOD_DELAUNAY, sc, out, st);
}

static int canon_m(const grid_t *g, const int lo[3], const int hi[3], march_scratch *sc, mesh *out, march_stats *st)
{
    return fcc_march_box_canonical(g, lo, hi, FCC_METHOD_DELAUNAY, sc, out, st);
}

const extractor EXTRACTOR_DELAUNAY = {"delaunay", LATTICE_FCC, 1,
                                      "fcc Delaunay cells: octahedra + tetrahedra (paper 3.1)", march, mesh_m, canon_m};
