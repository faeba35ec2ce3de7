/* Internal to the table generator (march/cubic/cubic_cases.c, cubic_compound.c): the
 * triangle pool being built, the cube's faces, and the compound configurations P7, P8, P9
 * (docs/sharp-boundary.md). */
#ifndef FCCMESH_MARCH_CUBIC_CUBIC_BUILD_H
#define FCCMESH_MARCH_CUBIC_CUBIC_BUILD_H
#include <stdint.h>
#include "march/cubic/cubic_cases.h"

typedef struct ct_builder {
    ct_tri *t;
    uint32_t n, cap;
    int fail;
} ct_builder;

/* append a triangle (vertex offsets from the anchor, 1/VKEY_DEN units); sets fail on OOM */
void ct_put_tri(ct_builder *b, const int16_t v[3][3]);

/* corners of face f = 2 * axis + side, counter-clockwise seen from outside (set up first) */
extern int face_corner[6][4];

/* P7: the tetrahedron tet (0x96 or 0x69) in the context of emptiness byte eb */
void ct_build_p7(ct_builder *b, unsigned tet, unsigned eb, ct_entry *e);
/* P8: corner a, its 3 face-diagonal partners and its antipode, emptiness byte eb */
void ct_build_p8(ct_builder *b, int a, unsigned eb, ct_entry *e);
/* P9: 6 object corners, the 2 missing a face diagonal; returns 0 if occ is not P9 */
int ct_build_p9(ct_builder *b, unsigned occ, ct_entry *e);
int ct_is_tetra(unsigned occ);
int ct_p8_corner(unsigned occ); /* the corner a if occ is P8's 5 points, else -1 */

#endif
