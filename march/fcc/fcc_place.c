#include "march/fcc/fcc_place.h"
#include <math.h>
#include <stdlib.h>

#define Q (VKEY_DEN / FCC_PLACE_STEPS) /* key units per placement step */

typedef fcc_sampler sampler;

void fcc_sampler_init(fcc_sampler *s, const grid_t *g)
{
    s->g = g;
    s->mw = grid_min_weight(g);
    int lo[3], hi[3];
    s->identity = !grid_volume(g, lo, hi); /* no distances: slices and digitised shapes stay at the centres */
    for (int i = 0; i < FCC_SAMPLER_WAYS; i++)
        s->c[i].valid = 0;
}

/* The block of block coordinates (bx, by, bz), NULL if missing, through a direct-mapped
 * cache of lookups (missing blocks too): placement reads the few blocks around a vertex over
 * and over. */
static inline const grid_block *block_at(sampler *s, int bx, int by, int bz)
{
    unsigned slot = ((unsigned)bx ^ (unsigned)by * 3u ^ (unsigned)bz * 5u) & (FCC_SAMPLER_WAYS - 1);
    struct fcc_sampler_way *c = &s->c[slot];
    if (!c->valid || c->bx != bx || c->by != by || c->bz != bz) {
        c->b = grid_find_block(s->g, bx, by, bz);
        c->bx = bx, c->by = by, c->bz = bz;
        c->valid = 1;
    }
    return c->b;
}

/* class (1 occupied, 0 not: the block's occupancy bit, as the march reads it) and, if
 * observed, the value; *obs = 0 for unknown. b is the block holding (x, y, z), or NULL. */
static inline int sample_in(const sampler *s, const grid_block *b, int x, int y, int z, int *v, int *obs)
{
    if (!b) {
        *obs = 0;
        return 0;
    }
    const int ly = y & (GRID_B - 1), lz = z & (GRID_B - 1), lx = x & (GRID_B - 1);
    const int i = ((lz * GRID_B) + ly) * GRID_B + lx;
    *obs = b->w[i] >= s->mw;
    *v = b->v[i];
    return (b->occ[lz * GRID_B + ly] >> lx) & 1;
}

static int sample(sampler *s, int x, int y, int z, int *v, int *obs)
{
    return sample_in(s, block_at(s, grid_floor_div(x), grid_floor_div(y), grid_floor_div(z)), x, y, z, v, obs);
}

/* Where the surface crosses between two ends of other classes (ca: the first end's; v, o:
 * value and observed flag of each), as the fraction from the occupied end: 1/2 unless both
 * were observed, else from their values. */
static inline double fraction(int ca, int va, int oa, int vb, int ob)
{
    if (!oa || !ob)
        return 0.5;
    int vin = ca ? va : vb, vout = ca ? vb : va; /* vin > 0 >= vout */
    return (double)vin / (double)(vin - vout);
}

/* llround (half away from zero), exact for |x| < 2^52, without the libm call */
static inline int64_t round_away(double x)
{
    int64_t i = (int64_t)x; /* toward zero */
    double f = x - (double)i;  /* exact */
    return f >= 0.5 ? i + 1 : f <= -0.5 ? i - 1 : i;
}

static inline int32_t clampi(int64_t x, int64_t lo, int64_t hi) { return (int32_t)(x < lo ? lo : x > hi ? hi : x); }

/* The crossing on the edge a-b, whose every component of b - a is 0 or +-len (len 1: a
 * nearest-neighbour edge; 2: the split octahedron's diagonal), in 1/FCC_PLACE_STEPS-unit
 * steps from the occupied end, clamped 1/20 of the edge away from either end. The ends come
 * as scalars and are read from one block when they share it (mostly); k is the key of the
 * edge's midpoint (its centre, which the march emitted). Inlined with len a constant. */
static inline __attribute__((always_inline)) vkey place_edge(sampler *s, int ax, int ay, int az, int bx, int by,
                                                             int bz, vkey k, const int len, uint8_t *meas)
{
    const grid_block *ka = block_at(s, grid_floor_div(ax), grid_floor_div(ay), grid_floor_div(az));
    /* the same block when the coordinates agree above the block bits (two's complement) */
    const grid_block *kb = (unsigned)((ax ^ bx) | (ay ^ by) | (az ^ bz)) < GRID_B ? ka : block_at(s, grid_floor_div(bx), grid_floor_div(by), grid_floor_div(bz));
    int va = 0, vb = 0, oa, ob;
    const int ca = sample_in(s, ka, ax, ay, az, &va, &oa), cb = sample_in(s, kb, bx, by, bz, &vb, &ob);
    if (meas)
        *meas = (uint8_t)(oa && ob);
    if (ca == cb)
        return k; /* not a crossed edge: leave (cannot happen for a march vertex) */
    const int n = FCC_PLACE_STEPS * len; /* steps along the edge */
    const int32_t j = clampi(round_away(fraction(ca, va, oa, vb, ob) * n), n / 20, n - n / 20);
    /* from the occupied end f towards the other end e: f * VKEY_DEN + j * Q * (e - f) / len
     * per axis, i.e. from the midpoint k: k + (j - n / 2) * Q * (e - f) / len (the step per
     * axis is exact; e - f = +-(b - a)) */
    const int32_t st = (ca ? j - n / 2 : n / 2 - j) * Q;
    return vkey_make(k.x + st * ((bx - ax) / len), k.y + st * ((by - ay) / len), k.z + st * ((bz - az) / len));
}

static inline int floor840(int32_t x) { return x >= 0 ? x / VKEY_DEN : -((-x + VKEY_DEN - 1) / VKEY_DEN); }

static vkey place_cube(sampler *s, vkey k, uint8_t *meas)
{
    int m[3] = {floor840(k.x), floor840(k.y), floor840(k.z)};
    int c[4][3], nc = 0;
    for (int i = 0; i < 8; i++) {
        int p[3] = {m[0] + (i & 1), m[1] + ((i >> 1) & 1), m[2] + ((i >> 2) & 1)};
        if (!((p[0] + p[1] + p[2]) & 1)) {
            c[nc][0] = p[0], c[nc][1] = p[1], c[nc][2] = p[2];
            nc++;
        }
    }
    /* each corner sampled once; each pair's crossing by fraction(), as for an edge */
    int cl[4], ob[4], va[4];
    for (int i = 0; i < 4; i++) {
        va[i] = 0;
        cl[i] = sample(s, c[i][0], c[i][1], c[i][2], &va[i], &ob[i]);
    }
    if (meas)
        *meas = (uint8_t)(ob[0] && ob[1] && ob[2] && ob[3]);
    double sum[3] = {0, 0, 0};
    int n = 0;
    for (int i = 0; i < 4; i++)
        for (int j = i + 1; j < 4; j++) {
            if (cl[i] == cl[j])
                continue;
            int flip = !cl[i]; /* c[j] is the occupied end */
            double t = fraction(cl[i], va[i], ob[i], va[j], ob[j]);
            const int *from = flip ? c[j] : c[i], *to = flip ? c[i] : c[j];
            for (int a = 0; a < 3; a++)
                sum[a] += from[a] + t * (to[a] - from[a]);
            n++;
        }
    if (!n)
        return k;
    vkey r;
    int32_t *o = &r.x;
    for (int a = 0; a < 3; a++) {
        int64_t q = round_away(sum[a] / n * FCC_PLACE_STEPS);
        o[a] = clampi(q * Q, (int64_t)m[a] * VKEY_DEN + Q, (int64_t)(m[a] + 1) * VKEY_DEN - Q);
    }
    return r;
}

/* The placed key of the centre at half-unit coordinates h (key k = h * VKEY_DEN / 2): the
 * element's kind from the parities of h - two odd: an nn edge's midpoint; none: a lattice
 * point (odd: a split diagonal's centre); three: a unit cube's centre. */
/* meas (may be NULL): the vertex's kind, as fcc_key_measured gives it, from the ends read. */
static inline __attribute__((always_inline)) vkey place_half(sampler *s, int32_t hx, int32_t hy, int32_t hz, vkey k,
                                                             uint8_t *meas)
{
    const int odd[3] = {hx & 1, hy & 1, hz & 1}, nodd = odd[0] + odd[1] + odd[2];
    const int p[3] = {(int)(hx >> 1), (int)(hy >> 1), (int)(hz >> 1)}; /* floor (two's complement) */
    if (nodd == 2) { /* the pair of even ends */
        int a[3] = {p[0], p[1], p[2]}, b[3] = {p[0] + odd[0], p[1] + odd[1], p[2] + odd[2]};
        if ((a[0] + a[1] + a[2]) & 1) { /* the other diagonal */
            const int ax0 = odd[0] ? 0 : 1;
            a[ax0]++;
            b[ax0]--;
        }
        return place_edge(s, a[0], a[1], a[2], b[0], b[1], b[2], k, 1, meas);
    }
    if (nodd == 0 && ((p[0] + p[1] + p[2]) & 1)) /* the split octahedron's diagonal c -+ e_z (tetra) */
        return place_edge(s, p[0], p[1], p[2] - 1, p[0], p[1], p[2] + 1, k, 2, meas); /* c -+ e_z */
    if (nodd == 3)
        return place_cube(s, k, meas);
    if (meas) /* not a placed element (no vertex of the fast path lies on one) */
        *meas = (uint8_t)fcc_key_measured(s, k);
    return k;
}

/* Any key: those on the half-unit grid by their centre, the others (rd-e2's quarter points)
 * stay where they are. */
static vkey place(sampler *s, vkey k)
{
    const int32_t H = VKEY_DEN / 2;
    if (k.x % H || k.y % H || k.z % H)
        return k;
    return place_half(s, k.x / H, k.y / H, k.z / H, k, NULL);
}

vkey fcc_place_key(const grid_t *g, vkey k)
{
    sampler s;
    fcc_sampler_init(&s, g);
    return s.identity ? k : place(&s, k);
}

void fcc_place_column(fcc_sampler *s, int32_t hx, int32_t hy, int32_t hz0, uint64_t m, vkey *out)
{
    for (; m; m &= m - 1) {
        const int32_t hz = hz0 + __builtin_ctzll(m);
        const vkey k = vkey_make(hx * (VKEY_DEN / 2), hy * (VKEY_DEN / 2), hz * (VKEY_DEN / 2));
        *out++ = s->identity ? k : place_half(s, hx, hy, hz, k, NULL);
    }
}

void fcc_place_column_kinds(fcc_sampler *s, int32_t hx, int32_t hy, int32_t hz0, uint64_t m, vkey *out, uint8_t *meas)
{
    for (; m; m &= m - 1) {
        const int32_t hz = hz0 + __builtin_ctzll(m);
        const vkey k = vkey_make(hx * (VKEY_DEN / 2), hy * (VKEY_DEN / 2), hz * (VKEY_DEN / 2));
        *out++ = place_half(s, hx, hy, hz, k, meas++);
    }
}

void fcc_place(const grid_t *g, tri_soup *s, size_t from)
{
    sampler sm;
    fcc_sampler_init(&sm, g);
    if (sm.identity)
        return;
    for (size_t i = 3 * from; i < 3 * s->n; i++)
        s->k[i] = place(&sm, s->k[i]);
}

/* ---- measured vertices ---------------------------------------------------------------- */

static inline int observed(sampler *s, int x, int y, int z)
{
    const grid_block *b = block_at(s, grid_floor_div(x), grid_floor_div(y), grid_floor_div(z));
    if (!b)
        return 0;
    const int i = (((z & (GRID_B - 1)) * GRID_B) + (y & (GRID_B - 1))) * GRID_B + (x & (GRID_B - 1));
    return b->w[i] >= s->mw;
}

static inline int even3(const int p[3]) { return !((p[0] + p[1] + p[2]) & 1); }

/* Both ends observed, read from one block when they share it (mostly). */
static inline int observed2(sampler *s, int ax, int ay, int az, int bx, int by, int bz)
{
    const grid_block *ka = block_at(s, grid_floor_div(ax), grid_floor_div(ay), grid_floor_div(az));
    const grid_block *kb = (unsigned)((ax ^ bx) | (ay ^ by) | (az ^ bz)) < GRID_B ? ka : block_at(s, grid_floor_div(bx), grid_floor_div(by), grid_floor_div(bz));
    if (!ka || !kb)
        return 0;
    const int ia = (((az & (GRID_B - 1)) * GRID_B) + (ay & (GRID_B - 1))) * GRID_B + (ax & (GRID_B - 1));
    const int ib = (((bz & (GRID_B - 1)) * GRID_B) + (by & (GRID_B - 1))) * GRID_B + (bx & (GRID_B - 1));
    return ka->w[ia] >= s->mw && kb->w[ib] >= s->mw;
}

int fcc_key_measured(fcc_sampler *s, vkey k)
{
    if (s->identity)
        return 1;
    const int32_t c[3] = {k.x, k.y, k.z};
    int f[3], fr[3], nfr = 0;
    for (int a = 0; a < 3; a++) {
        f[a] = floor840(c[a]);
        fr[a] = c[a] != f[a] * VKEY_DEN;
        nfr += fr[a];
    }
    if (nfr == 3) { /* a unit cube: its four even corners */
        for (int i = 0; i < 8; i++) {
            int p[3] = {f[0] + (i & 1), f[1] + ((i >> 1) & 1), f[2] + ((i >> 2) & 1)};
            if (even3(p) && !observed(s, p[0], p[1], p[2]))
                return 0;
        }
        return 1;
    }
    if (nfr == 2) { /* a unit square across axes u, v: its two even corners, a diagonal */
        const int w = !fr[0] ? 0 : !fr[1] ? 1 : 2, u = w == 0 ? 1 : 0, v = w == 2 ? 1 : 2;
        int a[3] = {f[0], f[1], f[2]}, b[3] = {f[0], f[1], f[2]};
        b[u]++;
        if (even3(a))
            b[v]++; /* (0, 0) - (1, 1) */
        else
            a[v]++; /* (0, 1) - (1, 0) */
        return observed2(s, a[0], a[1], a[2], b[0], b[1], b[2]);
    }
    const int fa = nfr ? (fr[0] ? 0 : fr[1] ? 1 : 2) : 2; /* the fractional axis; z when none */
    int p[3] = {f[0], f[1], f[2]};
    if (nfr == 1 && even3(p))
        p[fa]++; /* the odd one of the two integer points around the fractional axis */
    if (nfr == 0 && even3(p))
        return observed(s, p[0], p[1], p[2]); /* a lattice point */
    int lo[3] = {p[0], p[1], p[2]}, hi[3] = {p[0], p[1], p[2]};
    lo[fa]--, hi[fa]++; /* the diagonal c -+ e around the odd point c */
    return observed2(s, lo[0], lo[1], lo[2], hi[0], hi[1], hi[2]);
}
