#include "march/fcc/fcc_march.h"
#include <stdlib.h>
#include <string.h>

#include "march/fcc/fcc_popcount.h"
#include "march/fcc/fcc_cases.h"
#include "march/fcc/fcc_place.h"

#define TX 62 /* cells per tile along x: the padded row (64 positions) is one word */
#define TY 62
#define TZ 30
/* the blocks a tile's padded box (n + 2 cells) can span per axis: march_core's blk[] */
#define TILE_BLOCKS(n) (((n) + 1) / GRID_B + 2)
_Static_assert(TILE_BLOCKS(TX) <= 5 && TILE_BLOCKS(TY) <= 5 && TILE_BLOCKS(TZ) <= 3, "blk[] too small for a tile");

/* The blocks of a tile's padded box into blk (grid_gather_rows_found's order); 1 if they are
 * all empty or all full: no mixed cell. */
static int tile_uniform(const grid_t *g, const int o[3], const int d[3], const grid_block **blk)
{
    int b0[3], b1[3], seen_empty = 0, seen_full = 0, mixed = 0;
    for (int a = 0; a < 3; a++) {
        b0[a] = grid_floor_div(o[a]);
        b1[a] = grid_floor_div(o[a] + d[a] - 1);
    }
    for (int z = b0[2]; z <= b1[2]; z++)
        for (int y = b0[1]; y <= b1[1]; y++)
            for (int x = b0[0]; x <= b1[0]; x++) {
                const grid_block *b = *blk++ = grid_find_block(g, x, y, z);
                if (!b || !b->n_occupied)
                    seen_empty = 1;
                else if (b->n_occupied == GRID_B_VOL / 2)
                    seen_full = 1;
                else
                    mixed = 1;
            }
    return !mixed && !(seen_empty && seen_full);
}

static int reserve(tri_soup *s, size_t more)
{
    if (s->n + more <= s->cap)
        return 0;
    size_t cap = s->cap ? 2 * s->cap : 1024;
    while (cap < s->n + more)
        cap *= 2;
    vkey *k = realloc(s->k, cap * 3 * sizeof *k);
    if (!k)
        return -1;
    s->k = k;
    s->cap = cap;
    return 0;
}

static int reserve_lin(fcc_lin *l, size_t more)
{
    if (l->n + more <= l->cap)
        return 0;
    size_t cap = l->cap ? 2 * l->cap : 1024;
    while (cap < l->n + more)
        cap *= 2;
    uint32_t *c = realloc(l->c, cap * 3 * sizeof *c);
    if (!c)
        return -1;
    l->c = c;
    l->cap = cap;
    return 0;
}

/* corner ids (x, y, z in lattice units): the anchor's id plus the case's cached offsets; the
 * bits of its distinct corners set */
static inline __attribute__((always_inline)) void emit_lin(fcc_lin *l, const fcc_case *c, const int32_t *off,
                                                           int noff, const int32_t *uoff, int nu, int x, int y, int z)
{
    const int64_t base = (2 * (int64_t)x - l->o[0]) * l->sx + (2 * (int64_t)y - l->o[1]) * l->sy + (2 * (int64_t)z - l->o[2]);
    uint32_t *d = l->c + 3 * l->n;
    uint64_t *mask = l->mask, *summ = l->summ;
    /* all noff slots (the room reserved per cell), not 3 * c->n: a fixed count has no loop
     * exit to mispredict, and the slots past the case's are overwritten by the next cell */
    for (int k = 0; k < noff; k++)
        d[k] = (uint32_t)base + (uint32_t)off[k];
    for (int k = 0; k < nu; k++) {
        const uint32_t id = (uint32_t)(base + uoff[k]);
        mask[id >> 6] |= UINT64_C(1) << (id & 63);
        summ[id >> 12] |= UINT64_C(1) << (id >> 6 & 63);
    }
    l->n += c->n;
}

/* A case's corner offsets (the width - 3 * c->n slots after them zero), and its distinct ones
 * (nu of them, in uoff). */
static void case_offsets(const fcc_lin *l, const fcc_case *c, int width, int32_t *off, int32_t *uoff, uint8_t *nu)
{
    int n = 0;
    for (int k = 3 * c->n; k < width; k++)
        off[k] = 0;
    for (int t = 0; t < c->n; t++)
        for (int k = 0; k < 3; k++) {
            const int32_t o = (int32_t)(c->v[t][k][0] * l->sx + c->v[t][k][1] * l->sy + c->v[t][k][2]);
            off[3 * t + k] = o;
            int seen = 0;
            for (int j = 0; j < n; j++)
                seen |= uoff[j] == o;
            if (!seen)
                uoff[n++] = o;
        }
    *nu = (uint8_t)n;
}

/* The offsets of every case in use, recomputed only when the strides or tables change. */
static void lin_cache(fcc_lin *l, const fcc_case *const six[64], const fcc_case (*tet)[16])
{
    struct fcc_lin_cache *k = &l->cache;
    if (k->valid && k->sx == l->sx && k->sy == l->sy && k->tet == (const void *)tet &&
        !memcmp(k->six, six, sizeof k->six))
        return;
    for (int i = 0; i < 64; i++) {
        k->six[i] = six[i];
        case_offsets(l, six[i], 3 * FCC_MAX_TRI, k->six_off[i], k->six_uoff[i], &k->six_nu[i]);
    }
    if (tet)
        for (int p = 0; p < 2; p++)
            for (int i = 0; i < 16; i++)
                case_offsets(l, &tet[p][i], 6, k->tet_off[p][i], k->tet_uoff[p][i], &k->tet_nu[p][i]);
    k->tet = tet;
    k->sx = l->sx;
    k->sy = l->sy;
    k->valid = 1;
}

static inline void emit(tri_soup *s, const fcc_case *c, int x, int y, int z)
{
    const int32_t h = VKEY_DEN / 2, bx = x * VKEY_DEN, by = y * VKEY_DEN, bz = z * VKEY_DEN;
    vkey *d = s->k + 3 * s->n;
    for (int t = 0; t < c->n; t++)
        for (int k = 0; k < 3; k++)
            *d++ = (vkey){bx + c->v[t][k][0] * h, by + c->v[t][k][1] * h, bz + c->v[t][k][2] * h};
    s->n += c->n;
}

/* The march, into centre keys (out) or corner ids (lin, when not NULL). */
static int march_core(const grid_t *g, const int lo[3], const int hi[3], fcc_method m, tri_soup *out, fcc_lin *lin,
                      march_stats *st)
{
    const fcc_tables *t = fcc_tables_get();
    if (!t || grid_lattice(g) != LATTICE_FCC)
        return -1;
    const fcc_case *six[64];
    const fcc_case(*tet)[16] = NULL;
    uint8_t choice[64] = {0};
    if (m == FCC_METHOD_RD) {
        /* the choices depend on the rotation only: kept per thread for the last one seen
         * (a grid's rotation is fixed, and per block they cost 1-2 % of a re-march) */
        static _Thread_local struct { int valid; double R[9]; uint8_t choice[64]; } rdc;
        const lattice_xf *xf = grid_xf(g);
        if (!rdc.valid || memcmp(rdc.R, xf->R, sizeof rdc.R)) {
            fcc_rd_choices(xf, rdc.choice);
            memcpy(rdc.R, xf->R, sizeof rdc.R);
            rdc.valid = 1;
        }
        memcpy(choice, rdc.choice, sizeof choice);
    }
    for (int i = 0; i < 64; i++)
        six[i] = m == FCC_METHOD_DELAUNAY ? &t->octa[i]
                 : m == FCC_METHOD_TETRA  ? &t->split[i]
                 : m == FCC_METHOD_RD     ? &t->rd[i][choice[i]]
                                          : &t->rd_e2[i];
    if (m == FCC_METHOD_DELAUNAY || m == FCC_METHOD_TETRA)
        tet = t->tetra;
    for (int a = 0; a < 3; a++)
        if (hi[a] <= lo[a])
            return 0;
    if (lin)
        lin_cache(lin, six, tet);
    /* scratch for the largest tile of this box (a 16^3 block needs 18^3 bytes, not a full tile) */
    int my = hi[1] - lo[1] < TY ? hi[1] - lo[1] : TY,
        mz = hi[2] - lo[2] < TZ ? hi[2] - lo[2] : TZ;
    uint64_t *rows = malloc(sizeof *rows * (size_t)(my + 2) * (mz + 2));
    if (!rows)
        return -1;
    uint64_t mixed_cells = 0;
    int r = 0;
    for (int z0 = lo[2]; z0 < hi[2] && !r; z0 += TZ)
        for (int y0 = lo[1]; y0 < hi[1] && !r; y0 += TY)
            for (int x0 = lo[0]; x0 < hi[0] && !r; x0 += TX) {
                int n[3] = {hi[0] - x0 < TX ? hi[0] - x0 : TX, hi[1] - y0 < TY ? hi[1] - y0 : TY,
                            hi[2] - z0 < TZ ? hi[2] - z0 : TZ};
                int o[3] = {x0 - 1, y0 - 1, z0 - 1}, d[3] = {n[0] + 2, n[1] + 2, n[2] + 2};
                const grid_block *blk[5 * 5 * 3]; /* TILE_BLOCKS of TX, TY, TZ at most */
                if (tile_uniform(g, o, d, blk))
                    continue;
                grid_gather_rows_found(g, o, d, blk, rows);
                const uint64_t cmask = ((UINT64_C(1) << n[0]) - 1) << 1;
                for (int z = 1; z <= n[2] && !r; z++)
                    for (int y = 1; y <= n[1]; y++) {
                        const uint64_t *R = rows + z * d[1] + y;
                        /* octahedra / rd at odd centres: corners +-x in this row, +-y, +-z rows */
                        uint64_t A = R[0], B = R[-1], C = R[1], D = R[-d[1]], E = R[d[1]];
                        uint64_t xp = A >> 1, xm = A << 1;
                        uint64_t any = xp | xm | B | C | D | E, all = xp & xm & B & C & D & E;
                        uint64_t mix = any & ~all & cmask;
                        if (mix) {
                            if (lin ? reserve_lin(lin, (size_t)popc64(mix) * FCC_MAX_TRI)
                                    : reserve(out, (size_t)popc64(mix) * FCC_MAX_TRI)) {
                                r = -1;
                                break;
                            }
                            mixed_cells += (uint64_t)popc64(mix);
                        }
                        while (mix) {
                            int i = __builtin_ctzll(mix);
                            mix &= mix - 1;
                            unsigned idx = (unsigned)((xp >> i) & 1) | (unsigned)((xm >> i) & 1) << 1 |
                                           (unsigned)((C >> i) & 1) << 2 | (unsigned)((B >> i) & 1) << 3 |
                                           (unsigned)((E >> i) & 1) << 4 | (unsigned)((D >> i) & 1) << 5;
                            if (lin)
                                emit_lin(lin, six[idx], lin->cache.six_off[idx], 3 * FCC_MAX_TRI, lin->cache.six_uoff[idx],
                                         lin->cache.six_nu[idx], o[0] + i, o[1] + y, o[2] + z);
                            else
                                emit(out, six[idx], o[0] + i, o[1] + y, o[2] + z);
                        }
                        if (!tet)
                            continue;
                        /* tetrahedra in the cubes with minimum corner in this row: each of the
                         * four rows (y..y+1, z..z+1) holds one lattice corner at x or x+1 */
                        uint64_t c0 = A | A >> 1, c1 = C | C >> 1, c2 = E | E >> 1, c3 = R[d[1] + 1] | R[d[1] + 1] >> 1;
                        mix = (c0 | c1 | c2 | c3) & ~(c0 & c1 & c2 & c3) & cmask;
                        if (mix) {
                            if (lin ? reserve_lin(lin, (size_t)popc64(mix) * 2) : reserve(out, (size_t)popc64(mix) * 2)) {
                                r = -1;
                                break;
                            }
                            mixed_cells += (uint64_t)popc64(mix);
                        }
                        while (mix) {
                            int i = __builtin_ctzll(mix);
                            mix &= mix - 1;
                            int x = o[0] + i, yy = o[1] + y, zz = o[2] + z;
                            unsigned idx = (unsigned)((c0 >> i) & 1) | (unsigned)((c1 >> i) & 1) << 1 |
                                           (unsigned)((c2 >> i) & 1) << 2 | (unsigned)((c3 >> i) & 1) << 3;
                            if (lin)
                                emit_lin(lin, &tet[(x + yy + zz) & 1][idx], lin->cache.tet_off[(x + yy + zz) & 1][idx], 6,
                                         lin->cache.tet_uoff[(x + yy + zz) & 1][idx], lin->cache.tet_nu[(x + yy + zz) & 1][idx],
                                         x, yy, zz);
                            else
                                emit(out, &tet[(x + yy + zz) & 1][idx], x, yy, zz);
                        }
                    }
            }
    free(rows);
    if (st)
        st->cells += mixed_cells;
    return r;
}

int fcc_march_box_centres(const grid_t *g, const int lo[3], const int hi[3], fcc_method m, tri_soup *out, march_stats *st)
{
    return march_core(g, lo, hi, m, out, NULL, st);
}

int fcc_march_box_lin(const grid_t *g, const int lo[3], const int hi[3], fcc_method m, fcc_lin *out, march_stats *st)
{
    return march_core(g, lo, hi, m, NULL, out, st);
}

int fcc_march_box(const grid_t *g, const int lo[3], const int hi[3], fcc_method m, tri_soup *out, march_stats *st)
{
    const size_t first = out->n;
    int r = fcc_march_box_centres(g, lo, hi, m, out, st);
    if (!r)
        fcc_place(g, out, first);
    return r;
}
