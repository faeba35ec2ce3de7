/* Vertex placement (march/fcc/fcc_place.h) on grids with a working volume, where it is not the
 * identity, against a computation of the test's own from docs/depth-fusion.md ("Vertices on
 * the surface"), which reads the grid only through grid_get / grid_get_weight and decides
 * occupancy by tests/grid/occ_oracle.h:
 *   - known crossings worked by hand (t = 3/4, 1/4, 1/2, the clamps at 1/20 and 19/20) on an
 *     nn edge, the split octahedron's diagonal and a unit cube;
 *   - random observed values on every nn edge direction, the diagonal c -+ e_z and unit cubes:
 *     the key equals t = v_in / (v_in - v_out) from the occupied end in 1/40 steps, clamped
 *     (a tie of the rounding may go either way); an unknown end gives the midpoint;
 *   - every vertex of delaunay, tetra and rd on a fused sphere (weights below and above the
 *     minimum, so some ends are unknown): the element its key lies on (the table in "Measured
 *     and fill"), and the key equal to the crossing computed on that element;
 *   - without a working volume placement leaves every key at its centre.
 */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>
#include <stdlib.h>
#include <string.h>
#include "grid/grid.h"
#include "march/extractor.h"
#include "march/fcc/fcc_place.h"
#include "mesh/mesh.h"
#include "tests/grid/occ_oracle.h"

#define D VKEY_DEN
#define MW 2 /* min_weight of the grids here */

static uint64_t rng = 99;
static uint32_t rnd(void)
{
    rng = rng * UINT64_C(6364136223846793005) + UINT64_C(1442695040888963407);
    return (uint32_t)(rng >> 33);
}

/* An fcc grid (identity transform) with the working volume blocks [-1, 0]^3. */
static grid_t *volume_grid(void)
{
    grid_t *g = grid_new(LATTICE_FCC, NULL);
    assert_non_null(g);
    grid_set_min_weight(g, MW);
    int blo[3] = {-1, -1, -1}, bhi[3] = {0, 0, 0};
    assert_int_equal(grid_set_volume(g, blo, bhi, NULL), 0);
    /* the table's occupancy (occ_oracle): hidden points count in the whole volume; the closure
     * hull that narrows that is tested on its own (tests/sources/test_closure_hull.c) */
    assert_int_equal(grid_set_closure(g, GRID_CLOSURE_VOLUME, NULL), 0);
    return g;
}

static void put(grid_t *g, const int p[3], int v, int w)
{
    assert_int_equal((p[0] + p[1] + p[2]) & 1, 0);
    grid_block *b = grid_get_block(g, grid_floor_div(p[0]), grid_floor_div(p[1]), grid_floor_div(p[2]));
    assert_non_null(b);
    int i = (((p[2] & 15) * GRID_B) + (p[1] & 15)) * GRID_B + (p[0] & 15);
    b->v[i] = (int8_t)v;
    b->w[i] = (uint8_t)w;
    grid_block_recount(g, b);
}

/* ---- the test's own placement ------------------------------------------------------------ */

typedef struct end { int p[3], v, occ, obs; } end;

static end read_end(const grid_t *g, const int p[3])
{
    end e;
    memcpy(e.p, p, sizeof e.p);
    e.v = grid_get(g, p[0], p[1], p[2]);
    int w = grid_get_weight(g, p[0], p[1], p[2]);
    const grid_block *b = grid_find_block(g, grid_floor_div(p[0]), grid_floor_div(p[1]), grid_floor_div(p[2]));
    e.occ = occ_oracle(e.v, w, MW, b ? b->in_volume : 0, 1);
    assert_true(e.occ >= 0);
    e.obs = w >= MW;
    return e;
}

/* The placed key on the segment a-b (b - a: components 0 or +-len), whose midpoint key is mid:
 * up to two candidates (a rounding tie), *nc of them. */
static void edge_expect(const grid_t *g, const int pa[3], const int pb[3], int len, vkey mid, vkey out[2], int *nc)
{
    end a = read_end(g, pa), b = read_end(g, pb);
    out[0] = out[1] = mid;
    *nc = 1;
    if (a.occ == b.occ)
        return;
    const end *f = a.occ ? &a : &b, *e = a.occ ? &b : &a; /* from the occupied end */
    const int64_t n = 40 * len;
    int64_t j[2] = {n / 2, n / 2};
    if (f->obs && e->obs) {
        /* n t = n vf / (vf - ve), rounded half away from zero, in integers */
        int64_t N = n * f->v, Dn = f->v - e->v;
        assert_true(f->v > 0 && e->v <= 0);
        j[0] = j[1] = (2 * N + Dn) / (2 * Dn);
        if ((2 * N) % Dn == 0 && ((2 * N / Dn) & 1)) { /* exactly halfway: either neighbour */
            j[1] = j[0] - 1;
            *nc = 2;
        }
    }
    for (int c = 0; c < *nc; c++) {
        int64_t jj = j[c] < n / 20 ? n / 20 : j[c] > n - n / 20 ? n - n / 20 : j[c];
        int32_t k[3];
        for (int x = 0; x < 3; x++) /* f + jj / n (e - f), in 1/840 units */
            k[x] = (int32_t)(f->p[x] * D + jj * (D / 40) * ((e->p[x] - f->p[x]) / len));
        out[c] = vkey_make(k[0], k[1], k[2]);
    }
}

static int key_eq(vkey a, vkey b) { return a.x == b.x && a.y == b.y && a.z == b.z; }

static int edge_ok(const grid_t *g, const int pa[3], const int pb[3], int len, vkey mid, vkey got)
{
    vkey want[2];
    int nc;
    edge_expect(g, pa, pb, len, mid, want, &nc);
    return key_eq(got, want[0]) || (nc == 2 && key_eq(got, want[1]));
}

/* The unit cube with origin m: per axis the range of keys allowed (two on a rounding tie). */
static int cube_ok(const grid_t *g, const int m[3], vkey centre, vkey got)
{
    end c[4];
    int nc = 0;
    for (int i = 0; i < 8; i++) {
        int p[3] = {m[0] + (i & 1), m[1] + ((i >> 1) & 1), m[2] + ((i >> 2) & 1)};
        if (!((p[0] + p[1] + p[2]) & 1))
            c[nc++] = read_end(g, p);
    }
    assert_int_equal(nc, 4);
    double sum[3] = {0, 0, 0};
    int n = 0;
    for (int i = 0; i < 4; i++)
        for (int j = i + 1; j < 4; j++) {
            if (c[i].occ == c[j].occ)
                continue;
            const end *f = c[i].occ ? &c[i] : &c[j], *e = c[i].occ ? &c[j] : &c[i];
            double t = f->obs && e->obs ? (double)f->v / (double)(f->v - e->v) : 0.5;
            for (int a = 0; a < 3; a++)
                sum[a] += f->p[a] + t * (e->p[a] - f->p[a]);
            n++;
        }
    if (!n)
        return key_eq(got, centre);
    const int32_t gk[3] = {got.x, got.y, got.z};
    for (int a = 0; a < 3; a++) {
        double x = sum[a] / n * 40;
        double lo = floor(x), fr = x - lo;
        int64_t q0 = fr >= 0.5 ? (int64_t)lo + 1 : (int64_t)lo, q1 = q0;
        if (fabs(fr - 0.5) < 1e-9)
            q0 = (int64_t)lo, q1 = (int64_t)lo + 1;
        int64_t kmin = (int64_t)m[a] * D + D / 40, kmax = (int64_t)(m[a] + 1) * D - D / 40;
        int64_t k0 = q0 * (D / 40), k1 = q1 * (D / 40);
        k0 = k0 < kmin ? kmin : k0 > kmax ? kmax : k0;
        k1 = k1 < kmin ? kmin : k1 > kmax ? kmax : k1;
        if (gk[a] != k0 && gk[a] != k1)
            return 0;
    }
    return 1;
}

static int floordiv(int32_t x) { return x >= 0 ? x / D : -((-x + D - 1) / D); }

/* The element key k lies on (docs/depth-fusion.md, "Measured and fill") and whether k is the
 * crossing on it. *kind: 0 edge, 1 diagonal, 2 cube, -1 none of these. */
static int vertex_ok(const grid_t *g, vkey k, int *kind)
{
    const int32_t c[3] = {k.x, k.y, k.z};
    int f[3], fr[3], nfr = 0, fa = 2;
    for (int a = 0; a < 3; a++) {
        f[a] = floordiv(c[a]);
        fr[a] = c[a] != f[a] * D;
        if (fr[a])
            nfr++, fa = a;
    }
    if (nfr == 3) {
        *kind = 2;
        vkey centre = vkey_make(f[0] * D + D / 2, f[1] * D + D / 2, f[2] * D + D / 2);
        return cube_ok(g, f, centre, k);
    }
    if (nfr == 2) { /* a unit square: the nn edge between its two even corners */
        int ends[2][3], ne = 0;
        for (int i = 0; i < 4 && ne < 2; i++) {
            int p[3] = {f[0], f[1], f[2]}, bit = 0;
            for (int a = 0; a < 3; a++)
                if (fr[a])
                    p[a] += (i >> bit++) & 1;
            if (!((p[0] + p[1] + p[2]) & 1))
                memcpy(ends[ne++], p, sizeof p);
        }
        assert_int_equal(ne, 2);
        *kind = 0;
        vkey mid = vkey_make((ends[0][0] + ends[1][0]) * D / 2, (ends[0][1] + ends[1][1]) * D / 2,
                             (ends[0][2] + ends[1][2]) * D / 2);
        return edge_ok(g, ends[0], ends[1], 1, mid, k);
    }
    /* one fractional axis (or none: the odd centre itself): the diagonal c -+ e_z of the
     * octahedron around the odd point c; placement moves only along z */
    int p[3] = {f[0], f[1], f[2]};
    if ((p[0] + p[1] + p[2]) % 2 == 0) {
        if (nfr == 0) {
            *kind = -1;
            return 0;
        }
        p[fa]++;
    }
    if (nfr == 1 && fa != 2) {
        *kind = -1;
        return 0;
    }
    *kind = 1;
    int lo[3] = {p[0], p[1], p[2] - 1}, hi[3] = {p[0], p[1], p[2] + 1};
    return edge_ok(g, lo, hi, 2, vkey_make(p[0] * D, p[1] * D, p[2] * D), k);
}

/* ---- known crossings ---------------------------------------------------------------------- */

static void test_known_crossings(void **st)
{
    (void)st;
    grid_t *g = volume_grid();
    /* nn edge (0,0,0)-(1,1,0), midpoint key (420, 420, 0) */
    const int a[3] = {0, 0, 0}, b[3] = {1, 1, 0};
    const vkey mid = vkey_make(420, 420, 0);
    struct { int va, vb; int32_t want; } e[] = {
        {30, -10, 630},  /* t = 30 / 40 = 3/4 from a: (0.75, 0.75, 0) */
        {10, -30, 210},  /* t = 1/4 */
        {50, -50, 420},  /* equal magnitudes: the midpoint */
        {127, 0, 798},   /* t = 1, clamped to 19/20 */
        {1, -127, 42},   /* t = 1/128, clamped to 1/20 */
        {20, -60, 210},  /* t = 1/4 */
        {7, -1, 735},    /* t = 7/8 = 35/40 */
    };
    for (size_t i = 0; i < sizeof e / sizeof e[0]; i++) {
        put(g, a, e[i].va, 10);
        put(g, b, e[i].vb, 10);
        vkey k = fcc_place_key(g, mid);
        assert_int_equal(k.x, e[i].want);
        assert_int_equal(k.y, e[i].want);
        assert_int_equal(k.z, 0);
        /* the other end occupied: measured from b, the mirror image */
        put(g, a, e[i].vb, 10);
        put(g, b, e[i].va, 10);
        k = fcc_place_key(g, mid);
        assert_int_equal(k.x, 840 - e[i].want);
        assert_int_equal(k.y, 840 - e[i].want);
    }
    /* an unknown end (w below the minimum, occupied as hidden): the midpoint */
    put(g, a, 100, 1);
    put(g, b, -100, 10);
    assert_true(key_eq(fcc_place_key(g, mid), mid));
    /* the split octahedron's diagonal around the odd point (1,0,0): ends (1,0,-1), (1,0,1) */
    const int lo[3] = {1, 0, -1}, hi[3] = {1, 0, 1};
    put(g, lo, 30, 10);
    put(g, hi, -10, 10);
    vkey k = fcc_place_key(g, vkey_make(840, 0, 0));
    assert_int_equal(k.x, 840);
    assert_int_equal(k.y, 0);
    assert_int_equal(k.z, 420); /* -1 + 3/4 * 2 = 0.5 */
    /* the unit cube at (2,2,2): even corners (2,2,2), (3,3,2), (3,2,3), (2,3,3); only (2,2,2)
     * occupied, every crossing at t = 1/2: the mean of three edge midpoints */
    const int cc[4][3] = {{2, 2, 2}, {3, 3, 2}, {3, 2, 3}, {2, 3, 3}};
    put(g, cc[0], 40, 10);
    for (int i = 1; i < 4; i++)
        put(g, cc[i], -40, 10);
    k = fcc_place_key(g, vkey_make(2 * 840 + 420, 2 * 840 + 420, 2 * 840 + 420));
    /* midpoints (2.5,2.5,2), (2.5,2,2.5), (2,2.5,2.5): mean (7/3, 7/3, 7/3); x 40 = 93.33 -> 93 */
    assert_int_equal(k.x, 93 * 21);
    assert_int_equal(k.y, 93 * 21);
    assert_int_equal(k.z, 93 * 21);
    grid_free(g);
}

/* ---- random values on each kind of element ------------------------------------------------ */

static int rnd_occ_value(void) { return 1 + (int)(rnd() % 127); }
static int rnd_free_value(void) { return -(int)(rnd() % 128); }

static void test_random_elements(void **st)
{
    (void)st;
    grid_t *g = volume_grid();
    static const int dirs[12][3] = {{1, 1, 0}, {1, -1, 0}, {-1, 1, 0}, {-1, -1, 0}, {1, 0, 1}, {1, 0, -1},
                                    {-1, 0, 1}, {-1, 0, -1}, {0, 1, 1}, {0, 1, -1}, {0, -1, 1}, {0, -1, -1}};
    int moved = 0;
    for (int it = 0; it < 6000; it++) {
        int kind = it % 3;
        int p[3];
        do {
            for (int a = 0; a < 3; a++)
                p[a] = -12 + (int)(rnd() % 24);
        } while ((p[0] + p[1] + p[2]) & 1);
        int unknown = rnd() % 8 == 0; /* one end below the minimum weight */
        if (kind == 0) {
            const int *d = dirs[rnd() % 12];
            int q[3] = {p[0] + d[0], p[1] + d[1], p[2] + d[2]}, occ_at_p = rnd() & 1;
            put(g, p, occ_at_p ? rnd_occ_value() : rnd_free_value(), unknown ? 1 : 5);
            put(g, q, occ_at_p ? rnd_free_value() : rnd_occ_value(), 5);
            if (unknown && !occ_at_p) /* an unknown end that is not occupied: seen as far free */
                put(g, p, -127, 1);
            vkey mid = vkey_make((p[0] + q[0]) * D / 2, (p[1] + q[1]) * D / 2, (p[2] + q[2]) * D / 2);
            vkey k = fcc_place_key(g, mid);
            if (!edge_ok(g, p, q, 1, mid, k))
                fail_msg("edge (%d,%d,%d)-(%d,%d,%d): key (%d,%d,%d)", p[0], p[1], p[2], q[0], q[1], q[2], k.x, k.y, k.z);
            moved += !key_eq(k, mid);
        } else if (kind == 1) {
            int c[3] = {p[0] + 1, p[1], p[2]}; /* odd */
            int lo[3] = {c[0], c[1], c[2] - 1}, hi[3] = {c[0], c[1], c[2] + 1}, occ_lo = rnd() & 1;
            put(g, lo, occ_lo ? rnd_occ_value() : rnd_free_value(), 5);
            put(g, hi, occ_lo ? rnd_free_value() : rnd_occ_value(), unknown ? 1 : 5);
            vkey mid = vkey_make(c[0] * D, c[1] * D, c[2] * D);
            vkey k = fcc_place_key(g, mid);
            if (!edge_ok(g, lo, hi, 2, mid, k))
                fail_msg("diagonal around (%d,%d,%d): key (%d,%d,%d)", c[0], c[1], c[2], k.x, k.y, k.z);
            moved += !key_eq(k, mid);
        } else {
            for (int i = 0; i < 8; i++) {
                int q[3] = {p[0] + (i & 1), p[1] + ((i >> 1) & 1), p[2] + ((i >> 2) & 1)};
                if (!((q[0] + q[1] + q[2]) & 1))
                    put(g, q, rnd() & 1 ? rnd_occ_value() : rnd_free_value(), unknown && i == 0 ? 1 : 5);
            }
            vkey centre = vkey_make(p[0] * D + D / 2, p[1] * D + D / 2, p[2] * D + D / 2);
            vkey k = fcc_place_key(g, centre);
            if (!cube_ok(g, p, centre, k))
                fail_msg("cube at (%d,%d,%d): key (%d,%d,%d)", p[0], p[1], p[2], k.x, k.y, k.z);
            moved += !key_eq(k, centre);
        }
    }
    assert_true(moved > 3000); /* most elements had a crossing off the centre */
    grid_free(g);
}

/* ---- every vertex of a march on a fused sphere -------------------------------------------- */

static grid_t *sphere_grid(void)
{
    grid_t *g = volume_grid();
    const double c[3] = {-1.37, -0.81, -1.13}, R = 9.3, T = 3;
    for (int z = -16; z < 16; z++)
        for (int y = -16; y < 16; y++)
            for (int x = -16; x < 16; x++) {
                if ((x + y + z) & 1)
                    continue;
                double d = sqrt((x - c[0]) * (x - c[0]) + (y - c[1]) * (y - c[1]) + (z - c[2]) * (z - c[2])) - R;
                long v = lrint(-127 * d / T);
                v = v > 127 ? 127 : v < -127 ? -127 : v;
                int w = 8, p[3] = {x, y, z};
                uint32_t r = rnd() % 48;
                if (r == 0) { /* never observed: hidden inside, unseen outside */
                    w = 0;
                    v = d < 0;
                } else if (r == 1) {
                    w = 1;
                }
                put(g, p, (int)v, w);
            }
    return g;
}

static void check_vertices(const grid_t *g, const char *method, const char *path, const mesh *m)
{
    assert_true(m->nt > 500);
    uint32_t kinds[3] = {0, 0, 0}, off_centre = 0;
    for (uint32_t i = 0; i < m->nv; i++) {
        int kind;
        if (!vertex_ok(g, m->v[i], &kind))
            fail_msg("%s (%s): vertex %u key (%d,%d,%d) (element kind %d) is not the crossing on its element", method,
                     path, i, m->v[i].x, m->v[i].y, m->v[i].z, kind);
        kinds[kind]++;
        /* off the half-unit grid: moved from its centre */
        off_centre += m->v[i].x % (D / 2) || m->v[i].y % (D / 2) || m->v[i].z % (D / 2);
    }
    print_message("%s (%s): %u vertices (edges %u, diagonals %u, cubes %u), %u off their centres\n", method, path,
                  m->nv, kinds[0], kinds[1], kinds[2], off_centre);
    assert_true(off_centre * 2 > m->nv); /* placement moved most of them */
}

/* Every path that marches: block by block (the soup placed by fcc_place), the welded whole box
 * and the canonical box (placed column by column as they are welded). */
static void test_march_vertices(void **st)
{
    (void)st;
    grid_t *g = sphere_grid();
    const char *methods[] = {"delaunay", "tetra", "rd"};
    march_scratch *sc = march_scratch_new();
    assert_non_null(sc);
    const int lo[3] = {-17, -17, -17}, hi[3] = {17, 17, 17};
    for (size_t mi = 0; mi < sizeof methods / sizeof methods[0]; mi++) {
        const extractor *ex = extractor_find(methods[mi]);
        assert_non_null(ex);
        mesh m = {0};
        assert_int_equal(march_full(g, ex, &m, NULL), 0);
        check_vertices(g, methods[mi], "full", &m);
        mesh_free(&m);
        assert_int_equal(march_welded(g, ex, &m, NULL), 0);
        check_vertices(g, methods[mi], "welded", &m);
        mesh_free(&m);
        assert_int_equal(march_box_canonical(ex, g, lo, hi, sc, &m, NULL), 0);
        check_vertices(g, methods[mi], "canonical box", &m);
        mesh_free(&m);
    }
    march_scratch_free(sc);
    grid_free(g);
}

/* Without a working volume (slices, digitised shapes) placement is the identity: every vertex
 * of a march stays at its element's centre (half-unit coordinates), and so does one key. */
static void test_identity_without_volume(void **st)
{
    (void)st;
    grid_t *g = grid_new(LATTICE_FCC, NULL);
    const int a[3] = {0, 0, 0}, b[3] = {1, 1, 0};
    assert_int_equal(grid_set(g, a[0], a[1], a[2], 30, NULL), 1);
    assert_int_equal(grid_set(g, b[0], b[1], b[2], -10, NULL), 0);
    vkey mid = vkey_make(420, 420, 0);
    assert_true(key_eq(fcc_place_key(g, mid), mid));
    for (int z = -6; z <= 6; z++) /* a ball of values of unequal sizes */
        for (int y = -6; y <= 6; y++)
            for (int x = -6; x <= 6; x++)
                if (!((x + y + z) & 1))
                    grid_set(g, x, y, z, (int8_t)(x * x + y * y + z * z < 20 ? 40 - x : -10 - y), NULL);
    const char *methods[] = {"delaunay", "tetra", "rd"};
    for (size_t mi = 0; mi < 3; mi++) {
        mesh m = {0};
        assert_int_equal(march_full(g, extractor_find(methods[mi]), &m, NULL), 0);
        assert_true(m.nt > 50);
        for (uint32_t i = 0; i < m.nv; i++)
            assert_true(m.v[i].x % (D / 2) == 0 && m.v[i].y % (D / 2) == 0 && m.v[i].z % (D / 2) == 0);
        mesh_free(&m);
    }
    grid_free(g);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_known_crossings),
        cmocka_unit_test(test_random_elements),
        cmocka_unit_test(test_march_vertices),
        cmocka_unit_test(test_identity_without_volume),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
