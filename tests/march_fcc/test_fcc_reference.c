/* delaunay against an independent slow reference mesher, cell by cell, from the paper's
 * construction as written in docs/fcc-geometry.md ("Cells", "Where the surface crosses a
 * face", "Triangulating a loop"), sharing no table or code with march/fcc/fcc_cases.c:
 *   cells: an octahedron at every odd point c (corners c +- e_i, 8 faces, one per octant) and
 *   a regular tetrahedron in every unit cube (its 4 even corners, 4 faces);
 *   a face whose corners are not all equal is crossed by the segment between the midpoints of
 *   the two edges at its lone corner, directed so that seen from outside the cell the object
 *   is on its right; the segments of a cell chain into loops;
 *   a loop of n vertices is spanned by n - 2 triangles in loop order, of minimum total area.
 * On small random grids written with grid_set (values +-16: every vertex stays at its edge
 * midpoint, march/fcc/fcc_place.c) every triangle of fcc_march's delaunay mesh must lie in one
 * loop of one cell with the loop's orientation, each loop must get n - 2 triangles that use
 * its edges once and their chords once in each direction (a triangulation of the loop), of
 * the minimum area found by brute force over all triangulations of the loop. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <cmocka.h>
#include "march/extractor.h"

static int sanitized(void) { const char *e = getenv("FCCMESH_SANITIZED"); return e && *e == '1'; }

static uint64_t rng_state = 0xfcc13bULL;
static uint32_t rnd(void)
{
    rng_state = rng_state * 6364136223846793005ULL + 1442695040888963407ULL;
    return (uint32_t)(rng_state >> 33);
}

enum { N = 16, LO = -1, HI = N + 1, NA = HI - LO, MAXL = 8 }; /* grid points [0,N)^3, anchors [LO,HI) */

static uint8_t occ[N][N][N];
static int O(int x, int y, int z)
{
    if (x < 0 || y < 0 || z < 0 || x >= N || y >= N || z >= N || ((x + y + z) & 1))
        return 0;
    return occ[z][y][x];
}

/* points in doubled coordinates (edge midpoints are integral) */
typedef struct ref_loop { int n; int v[MAXL][3]; int ntri; double area; int edge_use[MAXL]; int nch, ch[3 * MAXL][2]; } ref_loop;
typedef struct ref_cell { int nl; ref_loop l[2]; } ref_cell;
static ref_cell octa[NA][NA][NA], tetra[NA][NA][NA];

static int same(const int *a, const int *b) { return a[0] == b[0] && a[1] == b[1] && a[2] == b[2]; }

/* corners c[nc] (doubled), faces f[nf][3] (corner indices): the loops of the cell */
static void cell_loops(const int c[][3], int nc, const int f[][3], int nf, ref_cell *out)
{
    int lab[6], P[8][3], Q[8][3], ns = 0;
    double cen[3] = {0, 0, 0};
    for (int i = 0; i < nc; i++) {
        lab[i] = O(c[i][0] / 2, c[i][1] / 2, c[i][2] / 2);
        for (int a = 0; a < 3; a++)
            cen[a] += c[i][a] / (double)nc;
    }
    for (int k = 0; k < nf; k++) {
        const int *t = f[k];
        if (lab[t[0]] == lab[t[1]] && lab[t[1]] == lab[t[2]])
            continue;
        int o = lab[t[0]] == lab[t[1]] ? 2 : lab[t[0]] == lab[t[2]] ? 1 : 0; /* the lone corner */
        int j = t[(o + 1) % 3], kk = t[(o + 2) % 3], lone = t[o], obj = lab[lone] ? lone : j;
        int p[3], q[3];
        double n[3], u[3], w[3];
        for (int a = 0; a < 3; a++) {
            p[a] = (c[lone][a] + c[j][a]) / 2;
            q[a] = (c[lone][a] + c[kk][a]) / 2;
            n[a] = (c[t[0]][a] + c[t[1]][a] + c[t[2]][a]) / 3.0 - cen[a];
            u[a] = q[a] - p[a];
            w[a] = c[obj][a] - p[a];
        }
        double cr[3] = {u[1] * w[2] - u[2] * w[1], u[2] * w[0] - u[0] * w[2], u[0] * w[1] - u[1] * w[0]};
        int right = cr[0] * n[0] + cr[1] * n[1] + cr[2] * n[2] < 0; /* object on the right of p -> q */
        memcpy(P[ns], right ? p : q, sizeof P[ns]);
        memcpy(Q[ns], right ? q : p, sizeof Q[ns]);
        ns++;
    }
    out->nl = 0;
    int used[8] = {0};
    for (int s = 0; s < ns; s++) {
        if (used[s])
            continue;
        assert_true(out->nl < 2);
        ref_loop *l = &out->l[out->nl++];
        memset(l, 0, sizeof *l);
        int cur = s;
        while (!used[cur]) {
            used[cur] = 1;
            assert_true(l->n < MAXL);
            memcpy(l->v[l->n++], P[cur], sizeof l->v[0]);
            int nx = -1;
            for (int t = 0; t < ns; t++)
                if (same(P[t], Q[cur]))
                    nx = t;
            assert_true(nx >= 0);
            cur = nx;
        }
        assert_int_equal(cur, s); /* closed */
    }
}

static void reference(void)
{
    for (int z = LO; z < HI; z++)
        for (int y = LO; y < HI; y++)
            for (int x = LO; x < HI; x++) {
                ref_cell *oc = &octa[z - LO][y - LO][x - LO], *tc = &tetra[z - LO][y - LO][x - LO];
                oc->nl = tc->nl = 0;
                if ((x + y + z) & 1) {
                    int c[6][3], f[8][3];
                    for (int i = 0; i < 6; i++) {
                        int d[3] = {0, 0, 0};
                        d[i / 2] = i & 1 ? -1 : 1;
                        c[i][0] = 2 * (x + d[0]), c[i][1] = 2 * (y + d[1]), c[i][2] = 2 * (z + d[2]);
                    }
                    for (int s = 0; s < 8; s++)
                        f[s][0] = s & 1, f[s][1] = 2 + (s >> 1 & 1), f[s][2] = 4 + (s >> 2 & 1);
                    cell_loops(c, 6, f, 8, oc);
                }
                int c[4][3], nc = 0, f[4][3];
                for (int i = 0; i < 8; i++) {
                    int p[3] = {x + (i & 1), y + (i >> 1 & 1), z + (i >> 2 & 1)};
                    if (!((p[0] + p[1] + p[2]) & 1)) {
                        for (int a = 0; a < 3; a++)
                            c[nc][a] = 2 * p[a];
                        nc++;
                    }
                }
                for (int k = 0; k < 4; k++)
                    for (int i = 0, m = 0; i < 4; i++)
                        if (i != k)
                            f[k][m++] = i;
                cell_loops(c, 4, f, 4, tc);
            }
}

static double tri_area(const int *a, const int *b, const int *c)
{
    double u[3], w[3];
    for (int i = 0; i < 3; i++) {
        u[i] = b[i] - a[i];
        w[i] = c[i] - a[i];
    }
    double x = u[1] * w[2] - u[2] * w[1], y = u[2] * w[0] - u[0] * w[2], z = u[0] * w[1] - u[1] * w[0];
    return 0.5 * sqrt(x * x + y * y + z * z);
}

/* minimum area over all triangulations of the polygon v[i..j] (brute force recursion) */
static double min_area(const ref_loop *l, int i, int j)
{
    if (j - i < 2)
        return 0;
    double best = INFINITY;
    for (int k = i + 1; k < j; k++) {
        double a = tri_area(l->v[i], l->v[k], l->v[j]) + min_area(l, i, k) + min_area(l, k, j);
        best = a < best ? a : best;
    }
    return best;
}

static int loop_index(const ref_loop *l, const int *p)
{
    for (int i = 0; i < l->n; i++)
        if (same(l->v[i], p))
            return i;
    return -1;
}

/* the triangle t (doubled coordinates) in loop l in loop orientation: 1, and its edges noted */
static int take(ref_loop *l, int t[3][3])
{
    int k[3];
    for (int i = 0; i < 3; i++)
        if ((k[i] = loop_index(l, t[i])) < 0)
            return 0;
    /* loop orientation: going k0 -> k1 -> k2 forward around the loop is one turn */
    int d = (k[1] - k[0] + l->n) % l->n + (k[2] - k[1] + l->n) % l->n + (k[0] - k[2] + l->n) % l->n;
    assert_int_equal(d, l->n); /* else the triangle runs against the loop */
    for (int i = 0; i < 3; i++) {
        int a = k[i], b = k[(i + 1) % 3];
        if (b == (a + 1) % l->n)
            l->edge_use[a]++;
        else {
            assert_true(l->nch < 3 * MAXL);
            l->ch[l->nch][0] = a;
            l->ch[l->nch][1] = b;
            l->nch++;
        }
    }
    l->ntri++;
    l->area += tri_area(t[0], t[1], t[2]);
    return 1;
}

static void test_delaunay_equals_reference(void **unused)
{
    (void)unused;
    const extractor *ex = extractor_find("delaunay");
    assert_non_null(ex);
    int reps = sanitized() ? 6 : 40;
    uint64_t tris = 0, loops = 0;
    for (int r = 0; r < reps; r++) {
        grid_t *g = grid_new(LATTICE_FCC, NULL);
        assert_non_null(g);
        int pct = 10 + (int)(rnd() % 80);
        for (int z = 0; z < N; z++)
            for (int y = 0; y < N; y++)
                for (int x = 0; x < N; x++) {
                    occ[z][y][x] = (int)(rnd() % 100) < pct;
                    if (!((x + y + z) & 1))
                        assert_true(grid_set(g, x, y, z, (int8_t)(occ[z][y][x] ? GRID_LOGODDS_ONE : -GRID_LOGODDS_ONE), NULL) >= 0);
                }
        reference();
        mesh m;
        assert_int_equal(march_full(g, ex, &m, NULL), 0);
        for (uint32_t i = 0; i < m.nt; i++) {
            int t[3][3];
            double cen[3] = {0, 0, 0};
            for (int j = 0; j < 3; j++) {
                const vkey k = m.v[m.t[i][j]];
                const int32_t kc[3] = {k.x, k.y, k.z};
                for (int a = 0; a < 3; a++) {
                    assert_int_equal(kc[a] % (VKEY_DEN / 2), 0); /* at an edge midpoint */
                    t[j][a] = kc[a] / (VKEY_DEN / 2);
                    cen[a] += t[j][a] / 6.0; /* lattice units */
                }
            }
            /* candidate cells: the tetrahedron of the unit cube holding the centroid, the
             * octahedra at odd points around it */
            int found = 0, fl[3] = {(int)floor(cen[0]), (int)floor(cen[1]), (int)floor(cen[2])};
            for (int a = 0; a < 3; a++)
                assert_true(fl[a] >= LO && fl[a] < HI);
            ref_cell *tc = &tetra[fl[2] - LO][fl[1] - LO][fl[0] - LO];
            for (int l = 0; l < tc->nl && !found; l++)
                found = take(&tc->l[l], t);
            for (int dz = 0; dz <= 1 && !found; dz++)
                for (int dy = 0; dy <= 1 && !found; dy++)
                    for (int dx = 0; dx <= 1 && !found; dx++) {
                        int c[3] = {fl[0] + dx, fl[1] + dy, fl[2] + dz};
                        if (!((c[0] + c[1] + c[2]) & 1) || c[0] >= HI || c[1] >= HI || c[2] >= HI)
                            continue;
                        if (fabs(cen[0] - c[0]) + fabs(cen[1] - c[1]) + fabs(cen[2] - c[2]) >= 1)
                            continue;
                        ref_cell *oc = &octa[c[2] - LO][c[1] - LO][c[0] - LO];
                        for (int l = 0; l < oc->nl && !found; l++)
                            found = take(&oc->l[l], t);
                    }
            if (!found)
                fail_msg("grid %d: triangle (%d %d %d) (%d %d %d) (%d %d %d) (half units) is in no reference loop", r,
                         t[0][0], t[0][1], t[0][2], t[1][0], t[1][1], t[1][2], t[2][0], t[2][1], t[2][2]);
        }
        tris += m.nt;
        /* every loop is triangulated: n - 2 triangles, loop edges once, chords both ways, min area */
        for (int z = 0; z < NA; z++)
            for (int y = 0; y < NA; y++)
                for (int x = 0; x < NA; x++)
                    for (int kind = 0; kind < 2; kind++) {
                        ref_cell *cl = kind ? &tetra[z][y][x] : &octa[z][y][x];
                        for (int l = 0; l < cl->nl; l++) {
                            ref_loop *lp = &cl->l[l];
                            loops++;
                            if (lp->ntri != lp->n - 2)
                                fail_msg("grid %d: %s at (%d,%d,%d) loop of %d: %d triangles", r, kind ? "tetrahedron" : "octahedron",
                                         x + LO, y + LO, z + LO, lp->n, lp->ntri);
                            for (int e = 0; e < lp->n; e++)
                                assert_int_equal(lp->edge_use[e], 1);
                            assert_int_equal(lp->nch, 2 * (lp->n - 3));
                            for (int c = 0; c < lp->nch; c++) {
                                int back = 0;
                                for (int d = 0; d < lp->nch; d++)
                                    back += lp->ch[d][0] == lp->ch[c][1] && lp->ch[d][1] == lp->ch[c][0];
                                assert_int_equal(back, 1);
                            }
                            if (fabs(lp->area - min_area(lp, 0, lp->n - 1)) > 1e-9)
                                fail_msg("grid %d: loop of %d at (%d,%d,%d): area %g, minimum %g", r, lp->n, x + LO, y + LO, z + LO,
                                         lp->area, min_area(lp, 0, lp->n - 1));
                        }
                    }
        mesh_free(&m);
        grid_free(g);
    }
    printf("%d grids: %llu triangles in %llu reference loops\n", reps, (unsigned long long)tris, (unsigned long long)loops);
    assert_true(tris > 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_delaunay_equals_reference),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
