/* The boundary S of `sharp` against a slow reference written from the definitions (the seed
 * paper, section III-A, as read in docs/sharp-boundary.md "The boundary S"), point by point
 * with coordinates, sharing nothing with march/cubic/cubic_sharp_boundary.c:
 *   B0 = object points with a background 6-neighbour;
 *   pass 1: for each plane (i, j) and orientation (su, sv), with u = su e_i, v = sv e_j:
 *           p, p+u, p+2u, p+v, p+2v object and p+au+bv background for a, b in {1, 2};
 *   S1 = B0 + pass 1;
 *   pass 2, for each octant s: mask A: p object, p + k s_a e_a in S1 (k = 1, 2, every axis a),
 *           p + s*w background for every w in {1,2}^3; mask B: p object, p + s_a e_a and
 *           p + s_a e_a + s_b e_b (a != b) in S1, p + s*w background for w = (1,1,1),
 *           (2,1,1), (1,2,1), (1,1,2);
 *   S = S1 + pass 2.
 * On random volumes (octant voids with notches in solids, boxes and cavities, cells of 2-3
 * points, noise) both the byte form and the bit rows must equal the reference. So that a
 * weakened or dropped condition cannot pass unseen, the test counts for every condition of
 * every mask the points where it alone decides: the mask is the only reason for the point
 * (unique), or every condition of the mask but this one holds and nothing else adds the
 * point (a near miss: dropping the condition would add it); for B0, the points whose only
 * background 6-neighbour is in a given direction. Every count must be positive. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>
#include "march/cubic/cubic_sharp_boundary.h"

static int sanitized(void) { const char *e = getenv("FCCMESH_SANITIZED"); return e && *e == '1'; }

static uint64_t rng_state = 0x13b5eedull;
static uint32_t rnd(void)
{
    rng_state = rng_state * 6364136223846793005ULL + 1442695040888963407ULL;
    return (uint32_t)(rng_state >> 33);
}
static int rnd_in(int lo, int hi) { return lo + (int)(rnd() % (uint32_t)(hi - lo + 1)); }

enum { NX = 40, NY = 34, NZ = 34 };
enum { C_OBJ, C_BG, C_S1 }; /* what a condition requires at its offset */

typedef struct cond { int d[3], need; } cond;
typedef struct mask { int n; cond c[16]; } mask;

static mask P1[12], PA[8], PB[8];

static void add(mask *m, int x, int y, int z, int need) { m->c[m->n++] = (cond){{x, y, z}, need}; }

static void masks_init(void)
{
    int nm = 0;
    for (int i = 0; i < 3; i++)
        for (int j = i + 1; j < 3; j++)
            for (int su = -1; su <= 1; su += 2)
                for (int sv = -1; sv <= 1; sv += 2) {
                    mask *m = &P1[nm++];
                    m->n = 0;
                    add(m, 0, 0, 0, C_OBJ);
                    for (int a = 0; a <= 2; a++)
                        for (int b = 0; b <= 2; b++) {
                            if (a && b) {
                                int d[3] = {0, 0, 0};
                                d[i] = a * su;
                                d[j] = b * sv;
                                add(m, d[0], d[1], d[2], C_BG);
                            } else if (a || b) {
                                int d[3] = {0, 0, 0};
                                d[i] = a * su;
                                d[j] = b * sv;
                                add(m, d[0], d[1], d[2], C_OBJ);
                            }
                        }
                }
    for (int o = 0; o < 8; o++) {
        int s[3] = {o & 1 ? -1 : 1, o & 2 ? -1 : 1, o & 4 ? -1 : 1};
        mask *a = &PA[o], *b = &PB[o];
        a->n = b->n = 0;
        add(a, 0, 0, 0, C_OBJ);
        add(b, 0, 0, 0, C_OBJ);
        for (int ax = 0; ax < 3; ax++)
            for (int k = 1; k <= 2; k++) {
                int d[3] = {0, 0, 0};
                d[ax] = k * s[ax];
                add(a, d[0], d[1], d[2], C_S1);
            }
        for (int w = 0; w < 8; w++)
            add(a, s[0] * (1 + (w & 1)), s[1] * (1 + (w >> 1 & 1)), s[2] * (1 + (w >> 2 & 1)), C_BG);
        for (int ax = 0; ax < 3; ax++) {
            int d[3] = {0, 0, 0};
            d[ax] = s[ax];
            add(b, d[0], d[1], d[2], C_S1);
        }
        for (int ax = 0; ax < 3; ax++)
            for (int bx = ax + 1; bx < 3; bx++) {
                int d[3] = {0, 0, 0};
                d[ax] = s[ax];
                d[bx] = s[bx];
                add(b, d[0], d[1], d[2], C_S1);
            }
        static const int W[4][3] = {{1, 1, 1}, {2, 1, 1}, {1, 2, 1}, {1, 1, 2}};
        for (int w = 0; w < 4; w++)
            add(b, s[0] * W[w][0], s[1] * W[w][1], s[2] * W[w][2], C_BG);
    }
}

static uint8_t occ[NX * NY * NZ], ref1[NX * NY * NZ], ref[NX * NY * NZ];
static long idx(int x, int y, int z) { return ((long)z * NY + y) * NX + x; }
static int O(int x, int y, int z) { return occ[idx(x, y, z)]; }

/* number of failed conditions of m at (x,y,z); *which = the failed one if exactly one */
static int fails(const mask *m, int x, int y, int z, int *which)
{
    int n = 0;
    for (int k = 0; k < m->n; k++) {
        const cond *c = &m->c[k];
        int px = x + c->d[0], py = y + c->d[1], pz = z + c->d[2];
        int ok = c->need == C_OBJ ? O(px, py, pz) : c->need == C_BG ? !O(px, py, pz) : ref1[idx(px, py, pz)];
        if (!ok) {
            n++;
            *which = k;
        }
    }
    return n;
}

/* counters: B0 by direction; per mask, unique hits and near misses per condition */
static uint64_t b0dir[6], u1[12], n1[12][16], uA[8], nA[8][16], uB[8], nB[8][16];

static const int D6[6][3] = {{1, 0, 0}, {-1, 0, 0}, {0, 1, 0}, {0, -1, 0}, {0, 0, 1}, {0, 0, -1}};

static void reference(void)
{
    memset(ref1, 0, sizeof ref1);
    memset(ref, 0, sizeof ref);
    for (int z = 2; z < NZ - 2; z++)
        for (int y = 2; y < NY - 2; y++)
            for (int x = 2; x < NX - 2; x++) {
                int nbg = 0, dir = -1;
                for (int d = 0; d < 6; d++)
                    if (!O(x + D6[d][0], y + D6[d][1], z + D6[d][2])) {
                        nbg++;
                        dir = d;
                    }
                int b0 = O(x, y, z) && nbg > 0, hits = 0, hit = -1, f[12], w[12];
                for (int m = 0; m < 12; m++) {
                    f[m] = fails(&P1[m], x, y, z, &w[m]);
                    if (!f[m]) {
                        hits++;
                        hit = m;
                    }
                }
                ref1[idx(x, y, z)] = b0 || hits;
                if (O(x, y, z) && nbg == 1 && !hits)
                    b0dir[dir]++;
                if (!b0 && hits == 1)
                    u1[hit]++;
                if (!b0 && !hits)
                    for (int m = 0; m < 12; m++)
                        if (f[m] == 1)
                            n1[m][w[m]]++;
            }
    for (int z = SHARP_S_RADIUS; z < NZ - SHARP_S_RADIUS; z++)
        for (int y = SHARP_S_RADIUS; y < NY - SHARP_S_RADIUS; y++)
            for (int x = SHARP_S_RADIUS; x < NX - SHARP_S_RADIUS; x++) {
                long i = idx(x, y, z);
                if (ref1[i]) {
                    ref[i] = 1;
                    continue;
                }
                int hits = 0, hit = -1, f[16], w[16];
                for (int m = 0; m < 16; m++) {
                    f[m] = fails(m < 8 ? &PA[m] : &PB[m - 8], x, y, z, &w[m]);
                    if (!f[m]) {
                        hits++;
                        hit = m;
                    }
                }
                ref[i] = hits > 0;
                if (hits == 1)
                    (hit < 8 ? uA : uB)[hit & 7]++;
                if (!hits)
                    for (int m = 0; m < 16; m++)
                        if (f[m] == 1)
                            (m < 8 ? nA : nB)[m & 7][w[m]]++;
            }
}

static void fill_box(const int lo[3], const int hi[3], uint8_t v)
{
    for (int z = lo[2] < 0 ? 0 : lo[2]; z < hi[2] && z < NZ; z++)
        for (int y = lo[1] < 0 ? 0 : lo[1]; y < hi[1] && y < NY; y++)
            for (int x = lo[0] < 0 ? 0 : lo[0]; x < hi[0] && x < NX; x++)
                occ[idx(x, y, z)] = v;
}

static void volume(int kind)
{
    const int all_lo[3] = {0, 0, 0}, all_hi[3] = {NX, NY, NZ}, dim[3] = {NX, NY, NZ};
    fill_box(all_lo, all_hi, kind == 0 || kind == 2 || kind == 4);
    if (kind == 0) { /* solid with octant voids and notches around them */
        int ng = rnd_in(20, 60);
        for (int k = 0; k < ng; k++) {
            int q[3], s[3], sz[3];
            for (int a = 0; a < 3; a++) {
                q[a] = rnd_in(2, dim[a] - 3);
                s[a] = rnd() & 1 ? 1 : -1;
                sz[a] = rnd_in(2, 3);
            }
            for (int z = 1; z <= sz[2]; z++)
                for (int y = 1; y <= sz[1]; y++)
                    for (int x = 1; x <= sz[0]; x++) {
                        int p[3] = {q[0] + s[0] * x, q[1] + s[1] * y, q[2] + s[2] * z};
                        if (p[0] >= 0 && p[0] < NX && p[1] >= 0 && p[1] < NY && p[2] >= 0 && p[2] < NZ)
                            occ[idx(p[0], p[1], p[2])] = 0;
                    }
            /* notches: a point of the void refilled, a face diagonal (1,1,0) cleared (mask B
             * then fails), random flips nearby */
            int nn = rnd_in(0, 4);
            for (int i = 0; i < nn; i++) {
                int d[3], t = rnd_in(0, 2);
                for (int a = 0; a < 3; a++)
                    d[a] = t == 0 ? rnd_in(1, 2) : t == 1 ? 1 : rnd_in(-1, 4);
                if (t == 1)
                    d[rnd_in(0, 2)] = 0;
                int p[3] = {q[0] + s[0] * d[0], q[1] + s[1] * d[1], q[2] + s[2] * d[2]};
                if (p[0] >= 0 && p[0] < NX && p[1] >= 0 && p[1] < NY && p[2] >= 0 && p[2] < NZ)
                    occ[idx(p[0], p[1], p[2])] = t == 0 ? 1 : t == 1 ? 0 : occ[idx(p[0], p[1], p[2])] ^ 1;
            }
        }
    } else if (kind == 4) { /* octant voids {1,2}^3 with one point refilled, the arms of the
                               * concave corner made 6-border from the other side */
        int ng = rnd_in(20, 60);
        for (int k = 0; k < ng; k++) {
            int q[3], s[3];
            for (int a = 0; a < 3; a++) {
                q[a] = rnd_in(4, dim[a] - 5);
                s[a] = rnd() & 1 ? 1 : -1;
            }
            for (int w = 0; w < 8; w++)
                occ[idx(q[0] + s[0] * (1 + (w & 1)), q[1] + s[1] * (1 + (w >> 1 & 1)), q[2] + s[2] * (1 + (w >> 2 & 1)))] = 0;
            if (rnd() % 4) {
                int w = rnd_in(0, 7);
                occ[idx(q[0] + s[0] * (1 + (w & 1)), q[1] + s[1] * (1 + (w >> 1 & 1)), q[2] + s[2] * (1 + (w >> 2 & 1)))] = 1;
            }
            if (rnd() % 2) {
                int d[3] = {1, 1, 1};
                d[rnd_in(0, 2)] = 0;
                occ[idx(q[0] + s[0] * d[0], q[1] + s[1] * d[1], q[2] + s[2] * d[2])] = 0;
            }
            for (int a = 0; a < 3; a++)
                for (int j = 1; j <= 2; j++)
                    if (rnd() % 4) {
                        int d[3] = {0, 0, 0}, b = (a + 1 + (int)(rnd() & 1)) % 3;
                        d[a] = j * s[a];
                        d[b] = -s[b];
                        occ[idx(q[0] + d[0], q[1] + d[1], q[2] + d[2])] = 0;
                    }
        }
    } else if (kind == 1 || kind == 2) { /* boxes in background, or cavities in a solid */
        int nb = rnd_in(10, 40);
        for (int k = 0; k < nb; k++) {
            int lo[3], hi[3];
            for (int a = 0; a < 3; a++) {
                lo[a] = rnd_in(0, dim[a] - 2);
                hi[a] = lo[a] + rnd_in(1, 9);
            }
            fill_box(lo, hi, (uint8_t)(kind == 1 ? (k % 4 != 3) : (k % 4 == 3)));
        }
    } else { /* cells of 2-3 points */
        int pct = rnd_in(30, 70);
        for (int z = 0; z < NZ; z += 2)
            for (int y = 0; y < NY; y += 2)
                for (int x = 0; x < NX; x += 2) {
                    const int lo[3] = {x, y, z}, hi[3] = {x + rnd_in(2, 3), y + rnd_in(2, 3), z + rnd_in(2, 3)};
                    fill_box(lo, hi, (int)(rnd() % 100) < pct);
                }
    }
    int noise = rnd_in(0, 4);
    for (long i = 0; i < NX * NY * NZ; i++)
        if ((int)(rnd() % 200) < noise)
            occ[i] ^= 1;
}

/* A pass-1 arm point at distance 1 is implied: were it background, p would be a 6-border
 * point and in S1 anyway, so no volume can tell the condition from its absence. */
static int redundant(const cond *c)
{
    return c->need == C_OBJ && abs(c->d[0]) + abs(c->d[1]) + abs(c->d[2]) == 1;
}

static void test_boundary_equals_definition(void **unused)
{
    (void)unused;
    masks_init();
    int reps = sanitized() ? 40 : 240; /* the coverage below is asserted on the full run */
    const int dim[3] = {NX, NY, NZ};
    static uint8_t f[NX * NY * NZ];
    static uint64_t o[NY * NZ], s1[NY * NZ], s[NY * NZ];
    uint64_t npass1 = 0, npass2 = 0;
    for (int r = 0; r < reps; r++) {
        volume(r % 6 == 5 ? 4 : r % 6);
        reference();
        sharp_boundary_compute(occ, dim, f);
        memset(o, 0, sizeof o);
        for (int z = 0; z < NZ; z++)
            for (int y = 0; y < NY; y++)
                for (int x = 0; x < NX; x++)
                    o[z * NY + y] |= (uint64_t)O(x, y, z) << x;
        sharp_boundary_rows(o, dim, s1, s);
        for (int z = 2; z < NZ - 2; z++)
            for (int y = 2; y < NY - 2; y++)
                for (int x = 2; x < NX - 2; x++) {
                    long i = idx(x, y, z);
                    int far = x >= SHARP_S_RADIUS && y >= SHARP_S_RADIUS && z >= SHARP_S_RADIUS &&
                              x < NX - SHARP_S_RADIUS && y < NY - SHARP_S_RADIUS && z < NZ - SHARP_S_RADIUS;
                    int b1 = (f[i] & SB_S1) != 0, r1 = (int)(s1[z * NY + y] >> x & 1);
                    if (b1 != ref1[i] || r1 != ref1[i])
                        fail_msg("volume %d: S1 at (%d,%d,%d): reference %d, bytes %d, rows %d", r, x, y, z,
                                 ref1[i], b1, r1);
                    if (!far)
                        continue;
                    int b = (f[i] & SB_S) != 0, rs = (int)(s[z * NY + y] >> x & 1);
                    if (b != ref[i] || rs != ref[i])
                        fail_msg("volume %d: S at (%d,%d,%d): reference %d, bytes %d, rows %d (S1 %d)", r, x, y,
                                 z, ref[i], b, rs, ref1[i]);
                    npass2 += ref[i] && !ref1[i];
                }
    }
    for (int m = 0; m < 12; m++)
        npass1 += u1[m];
    printf("%d volumes: %llu points by pass 1 alone, %llu by pass 2\n", reps, (unsigned long long)npass1,
           (unsigned long long)npass2);
    /* every condition decides somewhere */
    int missing = 0;
    for (int d = 0; d < 6; d++)
        if (!b0dir[d]) {
            printf("B0: no point decided by direction %d alone\n", d);
            missing++;
        }
    const char *names[3] = {"pass-1", "pass-2 A", "pass-2 B"};
    for (int t = 0; t < 3; t++) {
        int nm = t ? 8 : 12;
        for (int m = 0; m < nm; m++) {
            const mask *mk = t == 0 ? &P1[m] : t == 1 ? &PA[m] : &PB[m];
            uint64_t u = t == 0 ? u1[m] : t == 1 ? uA[m] : uB[m];
            const uint64_t *nn = t == 0 ? n1[m] : t == 1 ? nA[m] : nB[m];
            if (!u) {
                printf("%s mask %d: never the only reason\n", names[t], m);
                missing++;
            }
            for (int k = 0; k < mk->n; k++)
                if (!nn[k] && !(t == 0 && redundant(&mk->c[k]))) {
                    printf("%s mask %d condition %d (%d,%d,%d need %d): no near miss\n", names[t], m, k, mk->c[k].d[0],
                           mk->c[k].d[1], mk->c[k].d[2], mk->c[k].need);
                    missing++;
                }
        }
    }
    if (!sanitized())
        assert_int_equal(missing, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_boundary_equals_definition),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
