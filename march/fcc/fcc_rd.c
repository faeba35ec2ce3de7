/* rd and rd-e2: rhombic dodecahedra of the shifted grid, one per odd point (paper section
 * 3.3). rd resolves case (e) by the rhombus whose normal is closest to R(1,1,1); rd-e2 uses
 * the Fig. 13 (e2) patches, valid only when sqrt(2) r' < r. Tables in march/fcc/fcc_cases.c. */
#include "march/fcc/fcc_weld.h"

static int march_rd(const grid_t *g, const int lo[3], const int hi[3], tri_soup *out, march_stats *st)
{
    return fcc_march_box(g, lo, hi, FCC_METHOD_RD, out, st);
}

static int march_rd_e2(const grid_t *g, const int lo[3], const int hi[3], tri_soup *out, march_stats *st)
{
    return fcc_march_box(g, lo, hi, FCC_METHOD_RD_E2, out, st);
}

static int mesh_rd(const grid_t *g, const int lo[3], const int hi[3], march_scratch *sc, mesh *out, march_stats *st)
{
    return fcc_march_box_mesh(g, lo, hi, FCC_METHOD_RD, sc, out, st);
}

static int canon_rd(const grid_t *g, const int lo[3], const int hi[3], march_scratch *sc, mesh *out, march_stats *st)
{
    return fcc_march_box_canonical(g, lo, hi, FCC_METHOD_RD, sc, out, st);
}

const extractor EXTRACTOR_RD = {"rd", LATTICE_FCC, 1,
                                "fcc rhombic dodecahedra, case (e) by the rhombus closest to R(1,1,1) (paper 3.3)",
                                march_rd, mesh_rd, canon_rd};
const extractor EXTRACTOR_RD_E2 = {"rd-e2", LATTICE_FCC, 1,
                                   "fcc rhombic dodecahedra with the (e2) patches of Fig. 13 (needs sqrt2 r' < r)",
                                   march_rd_e2, NULL, NULL};
