/* Invariant 2 of the design for the four fcc methods: balls, tori and genus-2 objects under
 * random rotations R and offsets t, digitised with sqrt(2) r' < r (r' = s, the covering
 * radius: docs/fcc-geometry.md), give closed, oriented 2-manifolds with the object's Euler
 * characteristic and one component. And the paper's Fig. 1 critical configuration gives the
 * outcomes of Fig. 12 per method. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdio.h>
#include "fcc_test_util.h"

static const char *const METHODS[] = {"delaunay", "tetra", "rd", "rd-e2"};

/* signed volume of a closed mesh, lattice units: > 0 iff the normals point outward */
static double signed_volume(const mesh *m)
{
    double v = 0;
    for (uint32_t i = 0; i < m->nt; i++) {
        double p[3][3];
        for (int j = 0; j < 3; j++)
            vkey_to_lattice(m->v[m->t[i][j]], p[j]);
        v += (p[0][0] * (p[1][1] * p[2][2] - p[1][2] * p[2][1]) - p[0][1] * (p[1][0] * p[2][2] - p[1][2] * p[2][0]) +
              p[0][2] * (p[1][0] * p[2][1] - p[1][1] * p[2][0])) / 6.0;
    }
    return v;
}

static void check_shape(const shape *sh, const lattice_xf *xf, double ext, int euler, const char *what)
{
    grid_t *g = digitised(xf, sh, ext, NULL);
    for (int m = 0; m < 4; m++) {
        const extractor *ex = extractor_find(METHODS[m]);
        assert_non_null(ex);
        mesh me;
        assert_int_equal(march_full(g, ex, &me, NULL), 0);
        mesh_topology tp;
        assert_int_equal(mesh_topology_compute(&me, &tp), 0);
        if (!tp.manifold || !tp.oriented || tp.euler != euler || tp.components != 1)
            fail_msg("%s %s (R=%.3f r=%.3f, rot %.6f %.6f %.6f %.6f, t %.4f %.4f %.4f): manifold %d oriented %d "
                     "euler %lld components %u boundary %llu nonmanifold e %llu v %u",
                     METHODS[m], what, sh->R, sh->r, xf->R[0], xf->R[1], xf->R[2], xf->R[4], xf->t[0], xf->t[1],
                     xf->t[2], tp.manifold, tp.oriented, (long long)tp.euler, tp.components,
                     (unsigned long long)tp.boundary_edges, (unsigned long long)tp.nonmanifold_edges,
                     tp.nonmanifold_vertices);
        if (!(signed_volume(&me) > 0))
            fail_msg("%s %s: signed volume %g, normals point inward", METHODS[m], what, signed_volume(&me));
        mesh_free(&me);
    }
    grid_free(g);
}

static void random_xf(lattice_xf *xf, uint64_t *s)
{
    xf_identity(xf);
    xf_set_rotation_deg(xf, 360 * rnd01(s), 360 * rnd01(s), 360 * rnd01(s));
    for (int a = 0; a < 3; a++)
        xf->t[a] = rnd01(s) - 0.5;
}

static void test_balls(void **state)
{
    (void)state;
    uint64_t s = 1;
    int n = sanitized() ? 8 : 60;
    for (int i = 0; i < n; i++) {
        lattice_xf xf;
        random_xf(&xf, &s);
        shape sh = {SHAPE_BALL, {rnd01(&s), rnd01(&s), rnd01(&s)}, 1.6 + 6.4 * i / n, 0};
        check_shape(&sh, &xf, sh.R, 2, "ball");
    }
}

static void test_tori(void **state)
{
    (void)state;
    uint64_t s = 2;
    int n = sanitized() ? 6 : 50;
    for (int i = 0; i < n; i++) {
        lattice_xf xf;
        random_xf(&xf, &s);
        double r = 1.6 + 1.6 * rnd01(&s);
        shape sh = {SHAPE_TORUS, {rnd01(&s), rnd01(&s), rnd01(&s)}, r + 1.6 + 4.0 * i / n, r};
        check_shape(&sh, &xf, sh.R + sh.r, 0, "torus");
    }
}

static void test_genus2(void **state)
{
    (void)state;
    uint64_t s = 3;
    int n = sanitized() ? 3 : 20;
    for (int i = 0; i < n; i++) {
        lattice_xf xf;
        random_xf(&xf, &s);
        double r = 2.0 + 1.0 * rnd01(&s);
        shape sh = {SHAPE_GENUS2, {rnd01(&s), rnd01(&s), rnd01(&s)}, r + 2.5 + 2.0 * i / n, r};
        check_shape(&sh, &xf, 2 * sh.R + sh.r, -2, "genus2");
    }
}

/* Fig. 1: two object points whose voxels share only a vertex (p and p + 2e, the odd point
 * between them is an octahedron / rd centre), everything else background. */
static void critical(int axis, const char *method, uint32_t components, int64_t euler)
{
    grid_t *g = grid_new(LATTICE_FCC, NULL);
    int p[3] = {1, 0, 0}, q[3] = {1, 0, 0};
    p[axis] -= 1;
    q[axis] += 1;
    assert_int_equal(grid_set(g, p[0], p[1], p[2], 16, NULL), 1);
    assert_int_equal(grid_set(g, q[0], q[1], q[2], 16, NULL), 1);
    mesh me;
    assert_int_equal(march_full(g, extractor_find(method), &me, NULL), 0);
    mesh_topology tp;
    assert_int_equal(mesh_topology_compute(&me, &tp), 0);
    assert_true(tp.manifold);
    assert_true(tp.oriented);
    assert_int_equal(tp.components, components);
    assert_int_equal(tp.euler, euler);
    mesh_free(&me);
    grid_free(g);
}

static void test_fig12(void **state)
{
    (void)state;
    /* along the split diagonal (z): Delaunay and rd two objects, tetra one */
    critical(2, "delaunay", 2, 4);
    critical(2, "tetra", 1, 2);
    critical(2, "rd", 2, 4);
    critical(2, "rd-e2", 2, 4);
    /* across the split (x, y): tetra sees two objects as well */
    critical(0, "tetra", 2, 4);
    critical(1, "tetra", 2, 4);
    critical(0, "delaunay", 2, 4);
    critical(1, "rd", 2, 4);
}

/* delaunay and tetra have no choices: any occupancy gives a closed oriented manifold */
static void test_noise(void **state)
{
    (void)state;
    uint64_t s = 4;
    int n = sanitized() ? 2 : 10;
    for (int k = 0; k < n; k++) {
        grid_t *g = grid_new(LATTICE_FCC, NULL);
        double dens = 0.2 + 0.6 * k / n;
        for (int z = 0; z < 12; z++)
            for (int y = 0; y < 12; y++)
                for (int x = 0; x < 12; x++)
                    if (fcc_is_point(x, y, z) && rnd01(&s) < dens)
                        grid_set(g, x, y, z, 16, NULL);
        for (int m = 0; m < 2; m++) {
            mesh me;
            assert_int_equal(march_full(g, extractor_find(METHODS[m]), &me, NULL), 0);
            mesh_topology tp;
            assert_int_equal(mesh_topology_compute(&me, &tp), 0);
            if (!tp.manifold || !tp.oriented)
                fail_msg("%s noise %.2f: boundary %llu nonmanifold e %llu v %u misoriented %llu", METHODS[m], dens,
                         (unsigned long long)tp.boundary_edges, (unsigned long long)tp.nonmanifold_edges,
                         tp.nonmanifold_vertices, (unsigned long long)tp.misoriented_edges);
            mesh_free(&me);
        }
        grid_free(g);
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fig12), cmocka_unit_test(test_balls), cmocka_unit_test(test_tori),
        cmocka_unit_test(test_genus2), cmocka_unit_test(test_noise),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
