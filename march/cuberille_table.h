/* Case tables of the cubic-lattice extractors, generated at first use from the cuberille's
 * face geometry (docs/sharp-boundary.md):
 *   sharp: index occ | S << 8 (S = boundary bits, a subset of occ; other indices are empty);
 *          face regions on corners, components flat (D = -C) or spanned (planar fan or a
 *          fan round the centre vertex = mean of the curve's boundary points).
 *   dmc:   index occ; face regions cut at edge midpoints, diagonal object corners joined.
 * Corner i of a cuberille is (i&1, i>>1&1, i>>2&1). A triangle is stored as three vertex
 * offsets from the anchor in units of 1/VKEY_DEN, oriented with dD = -dR (normals from
 * object to background). Tables are built once, thread-safely (pthread_once).
 */
#ifndef FCCMESH_MARCH_CUBERILLE_TABLE_H
#define FCCMESH_MARCH_CUBERILLE_TABLE_H
#include <stdint.h>

typedef struct ct_tri { int16_t v[3][3]; } ct_tri;

#define CT_NONMANIFOLD 1u   /* a component's curve passes a corner twice (P7-P9-like) */
#define CT_CENTRE 2u        /* uses a centre vertex (shortcut P3/P5/P6-like) */
#define CT_FLAT 4u          /* has a flat component (faces at boundary points) */

typedef struct ct_entry {
    uint32_t first;  /* index of the first triangle in the pool */
    uint16_t n;      /* triangles */
    uint8_t flags;   /* CT_* */
} ct_entry;

typedef struct cuberille_table {
    const ct_entry *e;   /* 65536 entries (sharp) or 256 (dmc) */
    const ct_tri *t;     /* the triangle pool */
    uint32_t nt;         /* triangles in the pool */
} cuberille_table;

const cuberille_table *cuberille_table_sharp(void);  /* NULL on allocation failure */
const cuberille_table *cuberille_table_dmc(void);

#endif
