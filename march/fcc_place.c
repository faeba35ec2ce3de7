#include "march/fcc_place.h"
#include <math.h>
#include <stdlib.h>
#include <string.h>

#define Q (VKEY_DEN / FCC_PLACE_STEPS) /* key units per placement step */

#define NB 4 /* a box's blocks looked up once: up to NB^3 of them */

typedef struct sampler {
    const grid_t *g;
    const grid_block *b;
    int bx, by, bz;
    uint8_t mw;
    int have_box, b0[3];
    const grid_block *box[NB][NB][NB];
} sampler;

/* class (1 occupied, 0 not) and, if observed, the value; *obs = 0 for unknown */
static int sample(sampler *s, int x, int y, int z, int *v, int *obs)
{
    int bx = grid_floor_div(x), by = grid_floor_div(y), bz = grid_floor_div(z);
    unsigned ix = (unsigned)(bx - s->b0[0]), iy = (unsigned)(by - s->b0[1]), iz = (unsigned)(bz - s->b0[2]);
    if (s->have_box && ix < NB && iy < NB && iz < NB) {
        s->b = s->box[iz][iy][ix];
        s->bx = bx, s->by = by, s->bz = bz;
    } else if (!s->b || bx != s->bx || by != s->by || bz != s->bz) {
        s->b = grid_find_block(s->g, bx, by, bz);
        s->bx = bx, s->by = by, s->bz = bz;
    }
    if (!s->b) {
        *obs = 0;
        return 0;
    }
    int i = (((z & (GRID_B - 1)) * GRID_B) + (y & (GRID_B - 1))) * GRID_B + (x & (GRID_B - 1));
    *obs = s->b->w[i] >= s->mw;
    *v = s->b->v[i];
    return grid_occ_rule(*v, s->b->w[i], s->mw, s->b->in_volume);
}

typedef struct corner { int cls, v, obs; } corner;

static corner at(sampler *s, const int p[3])
{
    corner c;
    c.cls = sample(s, p[0], p[1], p[2], &c.v, &c.obs);
    return c;
}

/* Fraction from the occupied end to the other where the surface crosses, or -1 if the
 * classes agree; *flip = 1 if b is the occupied end. */
static double crossing_of(corner a, corner b, int *flip)
{
    if (a.cls == b.cls)
        return -1;
    *flip = !a.cls;
    if (!a.obs || !b.obs)
        return 0.5;
    int vin = a.cls ? a.v : b.v, vout = a.cls ? b.v : a.v; /* vin > 0 >= vout */
    return (double)vin / (double)(vin - vout);
}

static double crossing(sampler *s, const int a[3], const int b[3], int *flip)
{
    return crossing_of(at(s, a), at(s, b), flip);
}

static inline int32_t clampi(int64_t x, int64_t lo, int64_t hi) { return (int32_t)(x < lo ? lo : x > hi ? hi : x); }

static vkey place_edge(sampler *s, const int a[3], const int b[3], vkey k)
{
    int flip = 0;
    double t = crossing(s, a, b, &flip);
    if (t < 0)
        return k; /* not a crossed edge: leave (cannot happen for a march vertex) */
    const int *from = flip ? b : a, *to = flip ? a : b;
    int len = 0; /* edge length in steps along its longest axis difference */
    for (int i = 0; i < 3; i++)
        len = abs(to[i] - from[i]) > len ? abs(to[i] - from[i]) : len;
    int n = FCC_PLACE_STEPS * len; /* steps along the edge */
    int64_t j = (int64_t)llround(t * n);
    j = clampi(j, n / 20, n - n / 20);
    vkey r;
    int32_t *o = &r.x;
    for (int i = 0; i < 3; i++)
        o[i] = (int32_t)((int64_t)from[i] * VKEY_DEN + j * Q * (to[i] - from[i]) / len);
    return r;
}

static inline int fdiv840(int32_t x);
static vkey place_cube(sampler *s, vkey k)
{
    int m[3] = {fdiv840(k.x), fdiv840(k.y), fdiv840(k.z)};
    int c[4][3], nc = 0;
    for (int i = 0; i < 8; i++) {
        int p[3] = {m[0] + (i & 1), m[1] + ((i >> 1) & 1), m[2] + ((i >> 2) & 1)};
        if (!((p[0] + p[1] + p[2]) & 1)) {
            c[nc][0] = p[0], c[nc][1] = p[1], c[nc][2] = p[2];
            nc++;
        }
    }
    double sum[3] = {0, 0, 0};
    int n = 0;
    corner cc[4];
    for (int i = 0; i < 4; i++)
        cc[i] = at(s, c[i]);
    for (int i = 0; i < 4; i++)
        for (int j = i + 1; j < 4; j++) {
            int flip = 0;
            double t = crossing_of(cc[i], cc[j], &flip);
            if (t < 0)
                continue;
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
        int64_t q = llround(sum[a] / n * FCC_PLACE_STEPS);
        o[a] = clampi(q * Q, (int64_t)m[a] * VKEY_DEN + Q, (int64_t)(m[a] + 1) * VKEY_DEN - Q);
    }
    return r;
}

static inline int fdiv840(int32_t x) { return x >= 0 ? x / VKEY_DEN : -((-x + VKEY_DEN - 1) / VKEY_DEN); }
static inline int fmod840(int32_t x) { return x - fdiv840(x) * VKEY_DEN; }

static vkey place(sampler *s, vkey k)
{
    int r[3] = {fmod840(k.x), fmod840(k.y), fmod840(k.z)};
    int half = 0, zero = 0;
    for (int i = 0; i < 3; i++) {
        half += r[i] == VKEY_DEN / 2;
        zero += r[i] == 0;
    }
    int p[3] = {fdiv840(k.x), fdiv840(k.y), fdiv840(k.z)};
    if (half == 2 && zero == 1) { /* nn edge midpoint: the pair of even ends */
        int ax[2], na = 0;
        for (int i = 0; i < 3; i++)
            if (r[i])
                ax[na++] = i;
        int a[3] = {p[0], p[1], p[2]}, b[3] = {p[0], p[1], p[2]};
        b[ax[0]]++, b[ax[1]]++;
        if ((a[0] + a[1] + a[2]) & 1) { /* the other diagonal */
            a[ax[0]]++;
            b[ax[0]]--;
        }
        return place_edge(s, a, b, k);
    }
    if (zero == 3) { /* an odd point: the split octahedron's diagonal c -+ e_z (tetra) */
        if (!((p[0] + p[1] + p[2]) & 1))
            return k;
        int a[3] = {p[0], p[1], p[2] - 1}, b[3] = {p[0], p[1], p[2] + 1};
        return place_edge(s, a, b, k);
    }
    if (half == 3)
        return place_cube(s, k);
    return k;
}

vkey fcc_place_key(const grid_t *g, vkey k)
{
    sampler s = {.g = g, .mw = grid_min_weight(g)};
    return place(&s, k);
}

#define MEMO 2048 /* a vertex is in about six triangles: place each once */

void fcc_place(const grid_t *g, tri_soup *s, size_t from, const int lo[3], const int hi[3])
{
    int vlo[3], vhi[3];
    if (!grid_volume(g, vlo, vhi)) /* no distances: slices and digitised shapes stay at the centres */
        return;
    sampler sm = {.g = g, .mw = grid_min_weight(g)};
    /* vertices of cells anchored in [lo, hi) read points within 2 of the box */
    int b1[3];
    sm.have_box = 1;
    for (int a = 0; a < 3; a++) {
        sm.b0[a] = grid_floor_div(lo[a] - 2);
        b1[a] = grid_floor_div(hi[a] + 1);
        sm.have_box &= b1[a] - sm.b0[a] < NB;
    }
    if (sm.have_box)
        for (int z = 0; z <= b1[2] - sm.b0[2]; z++)
            for (int y = 0; y <= b1[1] - sm.b0[1]; y++)
                for (int x = 0; x <= b1[0] - sm.b0[0]; x++)
                    sm.box[z][y][x] = grid_find_block(g, sm.b0[0] + x, sm.b0[1] + y, sm.b0[2] + z);
    static _Thread_local vkey in[MEMO], out[MEMO];
    static _Thread_local uint8_t used[MEMO];
    memset(used, 0, sizeof used);
    for (size_t i = 3 * from; i < 3 * s->n; i++) {
        vkey k = s->k[i];
        uint32_t h = ((uint32_t)k.x * 0x9E3779B1u ^ (uint32_t)k.y * 0x85EBCA77u ^ (uint32_t)k.z * 0xC2B2AE3Du) >> 21;
        if (used[h] && vkey_eq(in[h], k)) {
            s->k[i] = out[h];
            continue;
        }
        vkey r = place(&sm, k);
        in[h] = k, out[h] = r, used[h] = 1;
        s->k[i] = r;
    }
}
