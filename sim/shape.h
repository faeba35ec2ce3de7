/* Analytic solids with exact signed distance (negative inside), in world units, and their
 * digitisation onto a grid: a lattice point is object iff its world position is inside.
 *   ball:   centre c, radius R
 *   torus:  centre c, major radius R, tube radius r, axis z
 *   box:    centre c, half-edge R, axis aligned
 *   lshape: the box minus its +x,+y quarter (a prism with one concave edge along z)
 *   genus2: two tori (R, r) centred at c -+ (R,0,0), joined by a smooth union of width r/2
 * Only the sign of genus2's and lshape's distance is exact away from the surface.
 */
#ifndef FCCMESH_SIM_SHAPE_H
#define FCCMESH_SIM_SHAPE_H
#include "grid/grid.h"

typedef enum { SHAPE_BALL, SHAPE_TORUS, SHAPE_BOX, SHAPE_LSHAPE, SHAPE_GENUS2 } shape_kind;

typedef struct shape {
    shape_kind kind;
    double c[3];
    double R, r;
} shape;

int shape_parse(const char *name, shape_kind *out); /* 0 ok, -1 unknown */
const char *shape_name(shape_kind k);
double shape_sdf(const shape *s, const double w[3]);
int shape_euler(shape_kind k);   /* Euler characteristic of its surface */

/* For every lattice point p of the box [lo, hi) set log-odds +GRID_LOGODDS_ONE where the
 * shape holds t + s*R*p, and -GRID_LOGODDS_ONE elsewhere when mark_free (else leave it).
 * Returns the number of object points, or -1 on allocation failure. */
long long shape_digitise(grid_t *g, const shape *s, const int lo[3], const int hi[3], int mark_free, flip_list *flips);

#endif
