/* `sharp`: the sharp-boundary representation on the cubic lattice (docs/sharp-boundary.md).
 *
 * Passes, per tile of at most 53 x 64 x 64 anchors (padded by SHARP_S_RADIUS + 1 below and
 * SHARP_S_RADIUS + 2 above, so a padded row is one 64-bit word):
 *   1. gather the occupancy as bit rows (march/cubic/cubic_bits.h); uniform tiles stop here;
 *   2. boundary S on the rows (sharp_boundary_rows: 6-border, pass 1 concave edges, pass 2
 *      concave corners), rows far from the background skipped by word tests;
 *   3. per anchor row of the tile and one layer round it, the mixed cuberilles by word
 *      operations; per cuberille index = occupancy byte | S byte << 8 into the generated
 *      table, resolved by its thin and claimed faces and, for P7/P8, its emptiness byte (the
 *      6 face neighbours);
 *   4. per cuberille of the tile, its triangles, with each lattice point among their vertices
 *      split when the 8 cuberilles round it do not make one disc there (cubic_split.h); count
 *      march_stats.nonmanifold (P9, two-sided P7/P8 graphs) and .unmapped (a diagonal
 *      path the paper keeps - the neighbour across its face is not empty - left unused).
 * A cuberille's entry depends on O and S at its 8 corners and on O at anchor - 1 .. anchor + 2
 * (the emptiness byte, thin and claimed faces); its output on the entries of the cuberilles at
 * anchor - 1 .. anchor + 1 (the split of its corners), hence on O at anchor - 5 .. anchor + 6:
 * reach 6. The output of a cell does not depend on the box it is marched in.
 */
#include <string.h>
#include "march/cubic/cubic_bits.h"
#include "march/cubic/cubic_march.h"
#include "march/cubic/cubic_cases.h"
#include "march/extractor.h"
#include "march/cubic/cubic_sharp_boundary.h"
#include "march/cubic/cubic_split.h"

#define PAD_LO (SHARP_S_RADIUS + 1)
#define PAD_HI (SHARP_S_RADIUS + 2)
enum {
    SHARP_TX = CB_MAX_X - PAD_LO - PAD_HI,
    SHARP_TYZ = 64,
    SHARP_ROWS = (SHARP_TYZ + PAD_LO + PAD_HI) * (SHARP_TYZ + PAD_LO + PAD_HI),
    EXT_ROWS = (SHARP_TYZ + 2) * (SHARP_TYZ + 2), /* anchor rows of a tile and one around it */
    VTX_ROWS = (SHARP_TYZ + 1) * (SHARP_TYZ + 1),  /* lattice-point rows of a tile's cuberilles */
    SHARP_WORDS = 3 * SHARP_ROWS + EXT_ROWS + 2 * VTX_ROWS + EXT_ROWS * 64
};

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

/* the table entry of the cuberille at bit i of anchor row `row`: its O and S corners, its
 * thin and claimed faces, its emptiness byte (P7/P8 and variants) */
static const ct_entry *cell_entry(const cuberille_table *tb, const uint64_t *o, const uint64_t *s, long row, int ny,
                                  int i)
{
    const uint64_t ro[4] = {o[row], o[row + 1], o[row + ny], o[row + ny + 1]};
    const uint64_t rs[4] = {s[row], s[row + 1], s[row + ny], s[row + ny + 1]};
    const unsigned idx = cubic_corners(ro, i) | cubic_corners(rs, i) << 8;
    const ct_entry *e = &tb->e[idx];
    unsigned u = 0;
    if (e->elig | e->diag) {
        const rows_at ra = {o, row, ny, i};
        if (e->elig)
            u = ct_thin_faces(tb, e->elig, idx & 255u, rows_occ, &ra);
        if (e->diag)
            u |= ct_claim_faces(tb, e->diag, idx & 255u, rows_occ, &ra);
    }
    if (e->ctx || u)
        e = ct_lookup2(tb, idx, emptiness_byte(o, row, ny, i), u);
    return e;
}

/* cubic_emit with the corners in `split` replaced by their copies: the vertex at corner k of
 * triangle j moved by off[k][j] key units */
static int emit_split(tri_soup *out, const cuberille_table *tb, const ct_entry *e, int x, int y, int z, unsigned split,
                      int16_t (*const off)[CS_MAXT][3])
{
    const int32_t b[3] = {x * VKEY_DEN, y * VKEY_DEN, z * VKEY_DEN};
    for (uint32_t t = e->first; t < e->first + e->n; t++) {
        const int16_t(*v)[3] = tb->t[t].v;
        vkey k3[3];
        for (int j = 0; j < 3; j++) {
            int32_t q[3] = {b[0] + v[j][0], b[1] + v[j][1], b[2] + v[j][2]};
            int c = 0, corner = 1;
            for (int a = 0; a < 3; a++) {
                corner &= v[j][a] == 0 || v[j][a] == VKEY_DEN;
                c |= (v[j][a] == VKEY_DEN) << a;
            }
            if (corner && (split >> c & 1))
                for (int a = 0; a < 3; a++)
                    q[a] += off[c][t - e->first][a];
            k3[j] = vkey_make(q[0], q[1], q[2]);
        }
        if (soup_push(out, k3[0], k3[1], k3[2]))
            return -1;
    }
    return 0;
}

/* Pass 1 fills, for the anchors of the tile and one layer round it, a mask per anchor row of
 * the mixed cuberilles and their entries (ent[row * 64 + bit]). Pass 2 emits the tile's
 * cuberilles; at each corner of a cuberille that is a vertex of its triangles, cs_split looks
 * at the 8 entries round that lattice point and may split it (cubic_split.h). */
static int sharp_tile(const grid_t *g, const int lo[3], const int hi[3], tri_soup *out, march_stats *st,
                      const cuberille_table *tb, uint64_t *scratch)
{
    int plo[3], dim[3];
    for (int a = 0; a < 3; a++) {
        plo[a] = lo[a] - PAD_LO;
        dim[a] = hi[a] - lo[a] + PAD_LO + PAD_HI;
    }
    uint64_t *o = scratch, *s1 = o + SHARP_ROWS, *s = s1 + SHARP_ROWS, *emask = s + SHARP_ROWS;
    uint64_t *vdone = emask + EXT_ROWS, *vsplit = vdone + VTX_ROWS; /* lattice points examined, split */
    const ct_entry **ent = (const ct_entry **)(void *)(vsplit + VTX_ROWS);
    if (cubic_gather_bits(g, plo, dim, o) != CB_MIXED)
        return 0; /* all background or all object: no cuberille has a patch */
    sharp_boundary_rows(o, dim, s1, s);
    const int ny = dim[1], w = hi[0] - lo[0], ey = hi[1] - lo[1] + 2;
    const uint64_t anchors = ((1ull << w) - 1) << PAD_LO, ext = ((1ull << (w + 2)) - 1) << (PAD_LO - 1);
    for (int z = lo[2] - 1; z <= hi[2]; z++)
        for (int y = lo[1] - 1; y <= hi[1]; y++) {
            const long row = (long)(z - plo[2]) * ny + (y - plo[1]), er = (long)(z - lo[2] + 1) * ey + (y - lo[1] + 1);
            const uint64_t ro[4] = {o[row], o[row + 1], o[row + ny], o[row + ny + 1]};
            uint64_t mixed = cubic_mixed(ro) & ext;
            emask[er] = mixed;
            while (mixed) {
                int i = __builtin_ctzll(mixed);
                mixed &= mixed - 1;
                ent[er * 64 + i] = cell_entry(tb, o, s, row, ny, i);
            }
        }
    int16_t off[8][CS_MAXT][3]; /* per corner, the offsets of its copies (cs_split) */
    const int vy = hi[1] - lo[1] + 1;
    memset(vdone, 0, (size_t)vy * (size_t)(hi[2] - lo[2] + 1) * sizeof *vdone);
    for (int z = lo[2]; z < hi[2]; z++)
        for (int y = lo[1]; y < hi[1]; y++) {
            const long row = (long)(z - plo[2]) * ny + (y - plo[1]), er = (long)(z - lo[2] + 1) * ey + (y - lo[1] + 1);
            uint64_t mixed = emask[er] & anchors;
            while (mixed) {
                int i = __builtin_ctzll(mixed);
                mixed &= mixed - 1;
                const ct_entry *e = ent[er * 64 + i];
                if (st) {
                    unsigned eb = e->dface ? emptiness_byte(o, row, ny, i) : 0;
                    st->cells++;
                    st->nonmanifold += (e->flags & CT_NONMANIFOLD) != 0;
                    st->unmapped += (e->flags & CT_UNMAPPED) || (e->dface & ~eb);
                }
                const int x = lo[0] + i - PAD_LO;
                if (!e->cmask || e->n > CS_MAXT) {
                    if (cubic_emit(out, tb, e, x, y, z))
                        return -1;
                    continue;
                }
                unsigned split = 0;
                for (unsigned cm = e->cmask; cm; cm &= cm - 1) {
                    const int k = __builtin_ctz(cm);
                    const long vr = (long)(z - lo[2] + (k >> 2 & 1)) * vy + (y - lo[1] + (k >> 1 & 1));
                    const uint64_t vb = 1ull << (i + (k & 1));
                    if ((vdone[vr] & vb) && !(vsplit[vr] & vb))
                        continue; /* one disc, decided by an earlier cuberille */
                    const ct_entry *cells[8];
                    for (int ci = 0; ci < 8; ci++) {
                        const int dx = (k & 1) + (ci & 1) - 1, dy = (k >> 1 & 1) + (ci >> 1 & 1) - 1,
                                  dz = (k >> 2 & 1) + (ci >> 2 & 1) - 1;
                        const long r2 = er + (long)dz * ey + dy;
                        cells[ci] = emask[r2] >> (i + dx) & 1 ? ent[r2 * 64 + i + dx] : NULL;
                    }
                    if (!(vdone[vr] & vb)) {
                        vdone[vr] |= vb;
                        vsplit[vr] = (vsplit[vr] & ~vb) | (cs_one_disc(tb, cells) ? 0 : vb);
                    }
                    if ((vsplit[vr] & vb) && cs_split(tb, cells, 7 - k, off[k]))
                        split |= 1u << k;
                }
                if (split ? emit_split(out, tb, e, x, y, z, split, off) : cubic_emit(out, tb, e, x, y, z))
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
    return cubic_tiles(g, lo, hi, tile, (size_t)SHARP_WORDS, out, st, tb, sharp_tile);
}

const extractor EXTRACTOR_SHARP = {
    .name = "sharp",
    .lattice = LATTICE_CUBIC,
    .reach = SHARP_S_RADIUS + 2,
    .summary = "cubic: sharp-boundary representation (6-border, concavity masks, restricted connectivity)",
    .march_box = sharp_march_box,
};
