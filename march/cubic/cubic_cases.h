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
#ifndef FCCMESH_MARCH_CUBIC_CUBIC_CASES_H
#define FCCMESH_MARCH_CUBIC_CUBIC_CASES_H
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
    uint8_t dface;   /* faces holding just two diagonal object corners whose path this entry
                      * should carry and does not (variants: claimed bridges no curve could
                      * take; thin variants of P7/P8/P9: all diagonal faces): unmapped when
                      * the neighbour across is not empty */
    uint8_t elig;    /* main entries: faces with 3 object corners whose right-angle corner rc is
                      * in S (diagonal blocked by rule B unless an arm is thin, ct_thin_faces) */
    uint8_t diag;    /* regular main entries: faces holding just two object corners, on a
                      * diagonal, whose bridge the cuberille may claim (ct_claim_faces) */
    uint8_t cmask;   /* sharp: the corners that are vertices of its triangles */
    uint32_t ub;     /* main entries with elig | diag: 1 + index in `ub` of 2^|elig | diag| - 1
                      * variants, the construction with the diagonals of the thin faces in U
                      * unblocked and the bridges of the claimed faces in U taken, U != 0, at
                      * index pext(U, elig | diag) - 1 */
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
    const ct_entry *ub;  /* sharp: thin-arm variants (ct_entry.ub) */
    uint32_t nub;
    const uint8_t *tcm;  /* sharp: per pool triangle, the corners among its vertices */
    const uint8_t (*tv)[3]; /* sharp: per pool triangle, its vertices: corner 0..7, or 8 + the
                             * index of the centre among its entry's distinct centres (< 4) */
    uint8_t fc[6][4];    /* corners of face f, counter-clockwise seen from outside */
} cuberille_table;

/* bits of v scattered to the set bits of mask, and back */
static inline unsigned ct_pdep(unsigned v, unsigned mask)
{
    unsigned r = 0;
    for (unsigned b = 1; mask; b <<= 1, mask &= mask - 1)
        if (v & b)
            r |= mask & -mask;
    return r;
}
static inline unsigned ct_pext(unsigned v, unsigned mask)
{
    unsigned r = 0;
    for (unsigned b = 1; mask; b <<= 1, mask &= mask - 1)
        if (v & mask & -mask)
            r |= b;
    return r;
}

/* the diagonal-face rule's claim (ct_claim_faces) of face g by the cuberille anchored at
 * anchor + c, |c| <= 1 on one axis, with every point read by occ_at */
static inline int ct_claims_at(const int c[3], int g, int (*occ_at)(const void *ctx, int dx, int dy, int dz),
                               const void *ctx)
{
    const int ga = g >> 1, gs = g & 1;
    int on = 0, onm = 0, own = 0, across = 0;
    for (int k = 0; k < 8; k++) {
        int d[3] = {c[0] + (k & 1), c[1] + (k >> 1 & 1), c[2] + (k >> 2 & 1)};
        const int b = occ_at(ctx, d[0], d[1], d[2]) != 0;
        if ((k >> ga & 1) == gs) {
            on += b;
            onm |= b << k;
            d[ga] += gs ? 1 : -1;
            across += occ_at(ctx, d[0], d[1], d[2]) != 0;
        } else
            own += b;
    }
    if (on != 2 || __builtin_popcount((unsigned)(__builtin_ctz((unsigned)onm) ^ (31 - __builtin_clz((unsigned)onm)))) != 2)
        return 0;
    return own > across || (own == across && own > 0 && gs == 0);
}

/* The thin-arm rule (docs/sharp-boundary.md): a face f in elig has object corners p1, rc, p3
 * (rc the right angle, in S) and background w = p1 + p3 - rc. Its diagonal p1-p3 is unblocked
 * when an arm is one point thin across the face: when p3 + (rc - p1) or p1 + (rc - p3), the
 * in-plane neighbours of p3 and p1 on the far side from w, is background. Both cuberilles
 * sharing f read the same two points. occ_at(ctx, dx, dy, dz) gives O at the anchor +
 * (dx, dy, dz), -1 <= d <= 2. Returns the set U of thin faces. */
static inline unsigned ct_thin_faces(const cuberille_table *tb, unsigned elig, unsigned occ,
                                     int (*occ_at)(const void *ctx, int dx, int dy, int dz), const void *ctx)
{
    unsigned u = 0;
    for (unsigned m = elig; m; m &= m - 1) {
        int f = __builtin_ctz(m), k = 0;
        while (occ >> tb->fc[f][k] & 1)
            k++;
        const int rc = tb->fc[f][(k + 2) & 3], p1 = tb->fc[f][(k + 1) & 3], p3 = tb->fc[f][(k + 3) & 3];
        int q1[3], q2[3];
        for (int a = 0; a < 3; a++) {
            int r = rc >> a & 1, d1 = (p1 >> a & 1) - r, d3 = (p3 >> a & 1) - r;
            q1[a] = r + d3 - d1;
            q2[a] = r + d1 - d3;
        }
        if (!occ_at(ctx, q1[0], q1[1], q1[2]) || !occ_at(ctx, q2[0], q2[1], q2[2])) {
            u |= 1u << f;
            continue;
        }
        /* the bridge rule: unblocked when a cuberille sharing f claims the diagonal face g
         * through the edge p-w (p = p1 or p3, w the missing corner) */
        const int w = tb->fc[f][k], a = f >> 1;
        for (int h = 0; h < 2 && !(u >> f & 1); h++) {
            const int pp = h ? p3 : p1, b = __builtin_ctz((unsigned)(pp ^ w)), cx = 3 - a - b;
            const int g = 2 * cx + (pp >> cx & 1);
            int c0[3] = {0, 0, 0}, c1[3] = {0, 0, 0};
            c1[a] = (f & 1) ? 1 : -1;
            if (ct_claims_at(c0, g, occ_at, ctx) || ct_claims_at(c1, g, occ_at, ctx))
                u |= 1u << f;
        }
    }
    return u;
}

/* The diagonal-face rule (docs/sharp-boundary.md): a face f in diag holds just two object
 * corners p, q (a diagonal). Of the two cuberilles sharing f, the one with more object corners
 * off f carries the bridge p-q (splits its curve there); on a tie the one above f (f is its
 * lower face, side 0) does, unless both have none. own = the cuberille's object corners off f,
 * across = the 4 points beyond f (anchor - 1 or anchor + 2 on f's axis), read by occ_at as in
 * ct_thin_faces; both cuberilles count the same 8 points. Returns the claimed faces. */
static inline unsigned ct_claim_faces(const cuberille_table *tb, unsigned diag, unsigned occ,
                                      int (*occ_at)(const void *ctx, int dx, int dy, int dz), const void *ctx)
{
    unsigned c = 0;
    for (unsigned m = diag; m; m &= m - 1) {
        int f = __builtin_ctz(m), a = f >> 1, side = f & 1, own = 0, across = 0;
        for (int k = 0; k < 4; k++) {
            int q = tb->fc[f][k], d[3] = {q & 1, q >> 1 & 1, q >> 2 & 1};
            own += occ >> (q ^ (1 << a)) & 1;
            d[a] += side ? 1 : -1;
            across += occ_at(ctx, d[0], d[1], d[2]) != 0;
        }
        if (own > across || (own == across && own > 0 && side == 0))
            c |= 1u << f;
    }
    return c;
}

/* the entry of index occ | S << 8 in the context of its emptiness byte, its thin faces and its
 * claimed diagonal faces u */
static inline const ct_entry *ct_lookup2(const cuberille_table *tb, unsigned idx, unsigned empty_byte, unsigned u)
{
    const ct_entry *e = &tb->e[idx];
    const unsigned vm = (unsigned)e->elig | e->diag;
    if (vm && (u & vm))
        return &tb->ub[e->ub - 1u + ct_pext(u & vm, vm) - 1u];
    return e->ctx ? &tb->ctx[e->ctx - 1u + (empty_byte & 63u)] : e;
}

/* the entry with no thin face */
static inline const ct_entry *ct_lookup(const cuberille_table *tb, unsigned idx, unsigned empty_byte)
{
    return ct_lookup2(tb, idx, empty_byte, 0);
}

const cuberille_table *cuberille_table_sharp(void);  /* NULL on allocation failure */
const cuberille_table *cuberille_table_dmc(void);

#endif
