/* `sharp`: the sharp-boundary representation on the cubic lattice (docs/sharp-boundary.md).
 *
 * Passes, per tile of at most 55 x 64 x 64 anchors (padded by SHARP_S_RADIUS below and
 * SHARP_S_RADIUS + 1 above, so a padded row is one 64-bit word):
 *   1. gather the occupancy as bit rows (march/cubic/cubic_bits.h); uniform tiles stop here;
 *   2. boundary S on the rows (sharp_boundary_rows: 6-border, pass 1 concave edges, pass 2
 *      concave corners), rows far from the background skipped by word tests;
 *   3. per anchor row, the mixed cuberilles by word operations; per cuberille index =
 *      occupancy byte | S byte << 8 into the generated table; P7/P8 entries are resolved by
 *      the cuberille's emptiness byte (the 6 face neighbours); emit its triangles; count
 *      march_stats.nonmanifold (P9, two-sided P7/P8 graphs) and .unmapped (a diagonal
 *      path the paper keeps - the neighbour across its face is not empty - left unused).
 * A cuberille's output depends on O and S at its 8 corners and on O at anchor - 1 .. anchor
 * + 2 (the emptiness byte), hence on O within distance 4 of its corners: reach 5. The output of a cell does not depend on the box it is marched in.
 */
#include "march/cubic/cubic_bits.h"
#include "march/cubic/cubic_march.h"
#include "march/cubic/cubic_cases.h"
#include "march/extractor.h"
#include "march/cubic/cubic_sharp_boundary.h"

#define PAD_LO SHARP_S_RADIUS
#define PAD_HI (SHARP_S_RADIUS + 1)
enum { SHARP_TX = CB_MAX_X - PAD_LO - PAD_HI, SHARP_TYZ = 64, SHARP_ROWS = (SHARP_TYZ + PAD_LO + PAD_HI) * (SHARP_TYZ + PAD_LO + PAD_HI) };

/* The emptiness byte (cubic_cases.h) of the cuberille at bit i of anchor row `row`: bit
 * 2a+s set when the 4 corners of the neighbour across that face, off the face, are all
 * background. Reads O at anchor - 1 .. anchor + 2 (inside the padding). */
static unsigned emptiness_byte(const uint64_t *o, long row, int ny, int i)
{
    const uint64_t c4 = o[row] | o[row + 1] | o[row + ny] | o[row + ny + 1];
    const uint64_t ym = o[row - 1] | o[row + ny - 1], yp = o[row + 2] | o[row + ny + 2];
    const uint64_t zm = o[row - ny] | o[row - ny + 1], zp = o[row + 2 * ny] | o[row + 2 * ny + 1];
    unsigned b = 0;
    b |= (unsigned)!(c4 >> (i - 1) & 1) << 0;
    b |= (unsigned)!(c4 >> (i + 2) & 1) << 1;
    b |= (unsigned)!(ym >> i & 3) << 2;
    b |= (unsigned)!(yp >> i & 3) << 3;
    b |= (unsigned)!(zm >> i & 3) << 4;
    b |= (unsigned)!(zp >> i & 3) << 5;
    return b;
}

typedef struct rows_at { const uint64_t *o; long row; int ny, i; } rows_at;
static int rows_occ(const void *ctx, int dx, int dy, int dz)
{
    const rows_at *r = ctx;
    return (int)(r->o[r->row + (long)dz * r->ny + dy] >> (r->i + dx) & 1);
}

static int sharp_tile(const grid_t *g, const int lo[3], const int hi[3], tri_soup *out, march_stats *st,
                      const cuberille_table *tb, uint64_t *scratch)
{
    int plo[3], dim[3];
    for (int a = 0; a < 3; a++) {
        plo[a] = lo[a] - PAD_LO;
        dim[a] = hi[a] - lo[a] + PAD_LO + PAD_HI;
    }
    uint64_t *o = scratch, *s1 = o + SHARP_ROWS, *s = s1 + SHARP_ROWS;
    if (cubic_gather_bits(g, plo, dim, o) != CB_MIXED)
        return 0; /* all background or all object: no cuberille has a patch */
    sharp_boundary_rows(o, dim, s1, s);
    const int ny = dim[1], w = hi[0] - lo[0];
    const uint64_t anchors = ((1ull << w) - 1) << PAD_LO;
    for (int z = lo[2]; z < hi[2]; z++)
        for (int y = lo[1]; y < hi[1]; y++) {
            const long row = (long)(z - plo[2]) * ny + (y - plo[1]);
            const uint64_t ro[4] = {o[row], o[row + 1], o[row + ny], o[row + ny + 1]};
            uint64_t mixed = cubic_mixed(ro) & anchors;
            if (!mixed)
                continue;
            const uint64_t rs[4] = {s[row], s[row + 1], s[row + ny], s[row + ny + 1]};
            while (mixed) {
                int i = __builtin_ctzll(mixed);
                mixed &= mixed - 1;
                const unsigned idx = cubic_corners(ro, i) | cubic_corners(rs, i) << 8;
                const ct_entry *e = &tb->e[idx];
                unsigned eb = 0, u = 0;
                if (e->elig | e->diag) {
                    const rows_at ra = {o, row, ny, i};
                    if (e->elig)
                        u = ct_thin_faces(tb, e->elig, idx & 255u, rows_occ, &ra);
                    if (e->diag)
                        u |= ct_claim_faces(tb, e->diag, idx & 255u, rows_occ, &ra);
                }
                if (e->ctx || (st && e->dface) || u)
                    eb = emptiness_byte(o, row, ny, i);
                if (e->ctx || u)
                    e = ct_lookup2(tb, idx, eb, u);
                if (st) {
                    st->cells++;
                    st->nonmanifold += (e->flags & CT_NONMANIFOLD) != 0;
                    st->unmapped += (e->flags & CT_UNMAPPED) || (e->dface & ~eb);
                }
                if (cubic_emit(out, tb, e, lo[0] + i - PAD_LO, y, z))
                    return -1;
            }
        }
    return 0;
}

static int sharp_march_box(const grid_t *g, const int lo[3], const int hi[3], tri_soup *out, march_stats *st)
{
    const cuberille_table *tb = cuberille_table_sharp();
    if (!tb || grid_lattice(g) != LATTICE_CUBIC)
        return -1;
    const int tile[3] = {SHARP_TX, SHARP_TYZ, SHARP_TYZ};
    return cubic_tiles(g, lo, hi, tile, 3 * (size_t)SHARP_ROWS, out, st, tb, sharp_tile);
}

const extractor EXTRACTOR_SHARP = {
    .name = "sharp",
    .lattice = LATTICE_CUBIC,
    .reach = SHARP_S_RADIUS + 1,
    .summary = "cubic: sharp-boundary representation (6-border, concavity masks, restricted connectivity)",
    .march_box = sharp_march_box,
};
