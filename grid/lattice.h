/* Lattices and their placement in the world.
 *
 * fcc:   the points p in Z^3 with x+y+z even; 12 nearest neighbours (+-1,+-1,0) and
 *        permutations. Delaunay cells: an octahedron around every odd point (its 6 axis
 *        neighbours are lattice points) and one regular tetrahedron per unit cube (the
 *        cube's 4 even corners). Per lattice point: 1 octahedron + 2 tetrahedra.
 * cubic: all of Z^3 (slice stacks).
 * World position of a lattice point p: w = t + s * R * p (spacing s, rotation R, translation t).
 */
#ifndef FCCMESH_GRID_LATTICE_H
#define FCCMESH_GRID_LATTICE_H
#include <stdbool.h>
#include <stdint.h>

typedef enum { LATTICE_FCC = 0, LATTICE_CUBIC = 1 } lattice_kind;

typedef struct lattice_xf {
    double s;    /* spacing: world length of one lattice unit */
    double R[9]; /* rotation, row-major */
    double t[3]; /* translation */
} lattice_xf;

extern const int FCC_NEIGHBOURS[12][3];

static inline bool fcc_is_point(int x, int y, int z) { return ((x + y + z) & 1) == 0; }
static inline bool lattice_is_point(lattice_kind k, int x, int y, int z)
{
    return k == LATTICE_CUBIC || fcc_is_point(x, y, z);
}

const char *lattice_name(lattice_kind k);                 /* "fcc" / "cubic" */
int lattice_parse(const char *name, lattice_kind *out);    /* 0 ok, -1 unknown */

void xf_identity(lattice_xf *xf);
/* R = Rz(az) * Ry(ay) * Rx(ax), angles in degrees. */
void xf_set_rotation_deg(lattice_xf *xf, double ax, double ay, double az);
void xf_to_world(const lattice_xf *xf, const double p[3], double w[3]);
void xf_to_lattice(const lattice_xf *xf, const double w[3], double p[3]);
/* R * v (a direction, no spacing or translation) */
void xf_rotate(const lattice_xf *xf, const double v[3], double out[3]);

#endif
