/* Case tables of the cubic-lattice extractors, generated at first use from the cuberille's
 * face geometry (docs/sharp-boundary.md):
 *   sharp: index occ | S << 8 (S = boundary bits, a subset of occ; other indices are empty);
 *          face regions on corners, components flat (D = -C) or spanned (planar fan or a
 *          fan round the centre vertex = mean of the curve's boundary points).
 *          P7/P8 (see CT_P7, CT_P8) depend on the emptiness byte too (ct_lookup), P9 is
 *          emitted as its non-manifold patch; docs/sharp-boundary.md gives every rule.
 *   dmc:   index occ; face regions cut at edge midpoints, diagonal object corners joined.
 * Corner i of a cuberille is (i&1, i>>1&1, i>>2&1). A triangle is stored as three vertex
 * offsets from the anchor in units of 1/VKEY_DEN, oriented with dD = -dR (normals from
 * object to background). Tables are built once, thread-safely (pthread_once).
 */
#ifndef FCCMESH_MARCH_CUBERILLE_TABLE_H
#define FCCMESH_MARCH_CUBERILLE_TABLE_H
#include <stdint.h>

typedef struct ct_tri { int16_t v[3][3]; } ct_tri;

#define CT_NONMANIFOLD 1u   /* non-manifold by design: P9, or a P7/P8 graph emitted two-sided */
#define CT_CENTRE 2u        /* uses a centre vertex (shortcut P3/P5/P6-like, P8 quads) */
#define CT_FLAT 4u          /* has a flat component (faces at boundary points) */
#define CT_UNMAPPED 8u      /* not one of the paper's P1-P9 (Fig. 11 kind); closed fallback patch */
#define CT_REPEAT 16u       /* a component's curve passes a corner twice (fallback tracing rule) */
#define CT_P7 32u           /* P7: boundary = a tetrahedron of 4 corners */
#define CT_P8 64u           /* P8: a corner, its 3 face-diagonal partners and its antipode */
#define CT_P9 128u          /* P9: 6 boundary corners, the 2 others a face diagonal */

typedef struct ct_entry {
    uint32_t first;  /* index of the first triangle in the pool */
    uint16_t n;      /* triangles */
    uint8_t flags;   /* CT_* */
    uint8_t cls;     /* context entries: P7 graph class 1..11, P8 graph class 1..4; else 0 */
    uint16_t ctx;    /* P7/P8 main entries: 1 + index of the first of their 64 context entries */
    uint8_t dface;   /* faces holding just two diagonal object corners whose path no patch of
                      * this entry uses: unmapped when the neighbour across is not empty */
} ct_entry;

/* Emptiness byte of a cuberille: bit f (f = 2*axis + side, side 1 = +e_axis; the paper's
 * L, R, D, T, B, F) is set when the cuberille across face f has all 4 of its corners off f
 * in the background. */
typedef struct cuberille_table {
    const ct_entry *e;   /* 65536 entries (sharp) or 256 (dmc) */
    const ct_tri *t;     /* the triangle pool */
    uint32_t nt;         /* triangles in the pool */
    const ct_entry *ctx; /* sharp: P7/P8 entries by emptiness byte (2 x 64 P7, 8 x 64 P8) */
    uint32_t nctx;
} cuberille_table;

/* the entry of index occ | S << 8 in the context of its emptiness byte */
static inline const ct_entry *ct_lookup(const cuberille_table *tb, unsigned idx, unsigned empty_byte)
{
    const ct_entry *e = &tb->e[idx];
    return e->ctx ? &tb->ctx[e->ctx - 1u + (empty_byte & 63u)] : e;
}

const cuberille_table *cuberille_table_sharp(void);  /* NULL on allocation failure */
const cuberille_table *cuberille_table_dmc(void);

#endif
