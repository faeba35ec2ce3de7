/* Issue 13's property: rotated and offset boxes, L-shapes and staircases at random poses.
 * Wherever dmc's mesh of the voxels is a closed manifold, sharp's is one too, with the same
 * Euler characteristic and one component, `unmapped` is 0, and sharp needs no more triangles
 * than dmc. FCCMESH_SHARP_POSES_VERBOSE=1 prints every pose and its counts;
 * FCCMESH_SHARP_POSES_N=k runs k poses (the first 100 are the asserted ones) and only reports. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <cmocka.h>
#include "march/extractor.h"
#include "mesh/mesh_topology.h"

extern const extractor EXTRACTOR_SHARP, EXTRACTOR_DMC;

static int env_on(const char *n) { const char *e = getenv(n); return e && *e == '1'; }

static uint64_t rng_state = 0x243f6a8885a308d3ull;
static uint64_t rnd(void)
{
    rng_state ^= rng_state << 13;
    rng_state ^= rng_state >> 7;
    rng_state ^= rng_state << 17;
    return rng_state;
}
static double urand(void) { return (double)(rnd() >> 11) / 9007199254740992.0; }

enum { K_BOX, K_LSHAPE, K_STAIRS, NKIND };
static const char *const KIND_NAME[NKIND] = {"box", "lshape", "staircase"};

typedef struct pose {
    int kind;
    double h[3];      /* half-extents */
    double rot[3][3]; /* body = rot * (p - c) */
    double c[3];      /* centre in lattice coordinates */
} pose;

/* body coordinates inside the solid (an axis-aligned solid in its own frame) */
static int inside_body(const pose *s, const double b[3])
{
    for (int a = 0; a < 3; a++)
        if (fabs(b[a]) > s->h[a])
            return 0;
    switch (s->kind) {
    case K_LSHAPE: /* minus the +x,+y quarter */
        return !(b[0] > 0 && b[1] > 0);
    case K_STAIRS: { /* three steps along x, rising in z */
        double t = (b[0] + s->h[0]) / (2 * s->h[0]); /* 0..1 */
        int step = t < 1.0 / 3 ? 0 : t < 2.0 / 3 ? 1 : 2;
        return b[2] + s->h[2] <= 2 * s->h[2] * (3 - step) / 3.0;
    }
    default:
        return 1;
    }
}

static void rotation(double ax, double ay, double az, double r[3][3])
{
    double cx = cos(ax), sx = sin(ax), cy = cos(ay), sy = sin(ay), cz = cos(az), sz = sin(az);
    double rx[3][3] = {{1, 0, 0}, {0, cx, -sx}, {0, sx, cx}};
    double ry[3][3] = {{cy, 0, sy}, {0, 1, 0}, {-sy, 0, cy}};
    double rz[3][3] = {{cz, -sz, 0}, {sz, cz, 0}, {0, 0, 1}};
    double t[3][3];
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            t[i][j] = 0;
            for (int k = 0; k < 3; k++)
                t[i][j] += ry[i][k] * rx[k][j];
        }
    for (int i = 0; i < 3; i++)
        for (int j = 0; j < 3; j++) {
            r[i][j] = 0;
            for (int k = 0; k < 3; k++)
                r[i][j] += rz[i][k] * t[k][j];
        }
}

static grid_t *digitise(const pose *s)
{
    grid_t *g = grid_new(LATTICE_CUBIC, NULL);
    assert_non_null(g);
    double m = sqrt(s->h[0] * s->h[0] + s->h[1] * s->h[1] + s->h[2] * s->h[2]) + 2;
    for (int z = (int)floor(s->c[2] - m); z <= (int)ceil(s->c[2] + m); z++)
        for (int y = (int)floor(s->c[1] - m); y <= (int)ceil(s->c[1] + m); y++)
            for (int x = (int)floor(s->c[0] - m); x <= (int)ceil(s->c[0] + m); x++) {
                double d[3] = {x - s->c[0], y - s->c[1], z - s->c[2]}, b[3];
                for (int i = 0; i < 3; i++)
                    b[i] = s->rot[i][0] * d[0] + s->rot[i][1] * d[1] + s->rot[i][2] * d[2];
                if (inside_body(s, b))
                    assert_true(grid_set(g, x, y, z, GRID_LOGODDS_ONE, NULL) >= 0);
            }
    return g;
}

static int closed_manifold(const mesh_topology *t) { return t->manifold && t->oriented && !t->boundary_edges; }

static void test_random_poses(void **unused)
{
    (void)unused;
    const char *more = getenv("FCCMESH_SHARP_POSES_N"); /* a longer run, to measure (not asserted) */
    const int n = more ? atoi(more) : env_on("FCCMESH_SANITIZED") ? 20 : 100,
              verbose = env_on("FCCMESH_SHARP_POSES_VERBOSE");
    int dmc_ok = 0, sharp_ok = 0, sharp_manifold = 0, bad = 0;
    uint64_t tri_s = 0, tri_d = 0;
    for (int i = 0; i < n; i++) {
        pose s;
        s.kind = i % NKIND;
        /* the draws in a fixed order (an argument list or a sum leaves it to the compiler:
         * clang and gcc drew different poses); this is the order gcc used for the figures */
        for (int a = 0; a < 3; a++) {
            s.h[a] = 3.5 + 4.5 * urand();
            const int half = (int)(rnd() % 16);
            s.c[a] = 0.5 * half + urand();
        }
        const double az = 2 * M_PI * urand(), ay = 2 * M_PI * urand(), ax = 2 * M_PI * urand();
        rotation(ax, ay, az, s.rot);
        grid_t *g = digitise(&s);
        mesh ms, md;
        march_stats st = {0};
        assert_int_equal(march_full(g, &EXTRACTOR_SHARP, &ms, &st), 0);
        assert_int_equal(march_full(g, &EXTRACTOR_DMC, &md, NULL), 0);
        mesh_topology ts, td;
        assert_int_equal(mesh_topology_compute(&ms, &ts), 0);
        assert_int_equal(mesh_topology_compute(&md, &td), 0);
        int dm = closed_manifold(&td), good = 1;
        if (dm) {
            dmc_ok++;
            good = closed_manifold(&ts) && ts.euler == td.euler && ts.components == 1 && td.components == 1 &&
                   st.unmapped == 0 && ms.nt <= md.nt;
            sharp_ok += good;
            sharp_manifold += closed_manifold(&ts) && ts.euler == td.euler && ts.components == 1;
            tri_s += ms.nt;
            tri_d += md.nt;
        }
        if (!good || verbose)
            printf("pose %d %s h %.2f %.2f %.2f: dmc %s euler %lld comps %u tris %u; sharp euler %lld comps %u tris %u "
                   "nonmanifold edges %llu vertices %u boundary %llu unmapped %llu%s\n",
                   i, KIND_NAME[s.kind], s.h[0], s.h[1], s.h[2], dm ? "closed manifold" : "not manifold",
                   (long long)td.euler, td.components, md.nt, (long long)ts.euler, ts.components, ms.nt,
                   (unsigned long long)ts.nonmanifold_edges, ts.nonmanifold_vertices,
                   (unsigned long long)ts.boundary_edges, (unsigned long long)st.unmapped, good ? "" : "  FAIL");
        bad += !good;
        mesh_free(&ms);
        mesh_free(&md);
        grid_free(g);
    }
    printf("%d poses: dmc closed manifold %d, sharp too (same Euler, one component) %d, and unmapped 0 %d; "
           "triangles on those sharp %llu dmc %llu\n",
           n, dmc_ok, sharp_manifold, sharp_ok, (unsigned long long)tri_s, (unsigned long long)tri_d);
    assert_true(dmc_ok >= n * 3 / 4); /* the property must not hold vacuously */
    /* Measured: 24 of 100 manifold before the thin-arm rule (2 with unmapped 0), 65 after (17),
     * 66 with the diagonal-face rule (64), 73 with thin components spanned (70), 100 with split
     * lattice points (97), 100 (99) with the bridge rule, 100 (100) with P9's claims. The full
     * property: every pose where dmc is a closed manifold. */
    if (!more)
        assert_int_equal(bad, 0);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_random_poses),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
