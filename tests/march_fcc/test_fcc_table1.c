/* Table 1 of the paper on a 16384-point image (the lattice points of the position cube
 * [0,32)^3): average triangle counts over 20 balls and 20 tori of different radii per method,
 * compared with the paper's figures, and the ordering rd < delaunay < tetra.
 *
 * The paper does not give its radii. Ours (docs/fcc-geometry.md): balls of radius
 * 2.5, 3.0, ..., 12.0 (from above the sampling limit sqrt 2 to the largest that leaves a
 * margin in the image); tori of tube radius 2.5 and major radius 3.5, 4.0, ..., 13.0 (the
 * largest fits the image exactly); all centred at the image centre (15.5, 15.5, 15.5), each under a
 * random lattice rotation about it (seeded; without it every torus axis would lie on the
 * tetra split diagonal, which inflates tetra's torus count by about 10%). Tolerance: 15% of the paper's figure: the counts grow with the surface area
 * (R^2 for balls, R r for tori), so shifting an unknown radius range by half a lattice unit
 * moves the averages by about 10%. The Delaunay / rd ratio, which does not depend on the
 * radii, is checked against the paper's to 5%. */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdio.h>
#include "fcc_test_util.h"

static const char *const METHODS[] = {"delaunay", "tetra", "rd", "rd-e2"};
static const double PAPER[2][3] = {{3207, 3725, 1944}, {3638, 4089, 2209}}; /* ball, torus */

static double average(shape_kind k, const char *method)
{
    const extractor *ex = extractor_find(method);
    double sum = 0;
    uint64_t seed = 11;
    for (int i = 0; i < 20; i++) {
        lattice_xf xf;
        xf_identity(&xf);
        xf_set_rotation_deg(&xf, 360 * rnd01(&seed), 360 * rnd01(&seed), 360 * rnd01(&seed));
        grid_t *g = grid_new(LATTICE_FCC, &xf);
        shape sh = {k, {0, 0, 0}, (k == SHAPE_BALL ? 2.5 : 3.5) + 0.5 * i, 2.5};
        double mid[3] = {15.5, 15.5, 15.5};
        xf_to_world(&xf, mid, sh.c);
        int lo[3] = {0, 0, 0}, hi[3] = {32, 32, 32};
        shape_digitise(g, &sh, lo, hi, 0, NULL);
        mesh m;
        assert_int_equal(march_full(g, ex, &m, NULL), 0);
        mesh_topology tp;
        assert_int_equal(mesh_topology_compute(&m, &tp), 0);
        assert_true(tp.manifold);
        assert_int_equal(tp.euler, k == SHAPE_BALL ? 2 : 0);
        sum += m.nt;
        mesh_free(&m);
        grid_free(g);
    }
    return sum / 20;
}

static void test_table1(void **state)
{
    (void)state;
    double avg[2][4];
    for (int s = 0; s < 2; s++)
        for (int m = 0; m < 4; m++)
            avg[s][m] = average(s ? SHAPE_TORUS : SHAPE_BALL, METHODS[m]);
    for (int s = 0; s < 2; s++)
        printf("table1 %s: delaunay %.1f (paper %.0f) tetra %.1f (paper %.0f) rd %.1f (paper %.0f) rd-e2 %.1f\n",
               s ? "torus" : "ball", avg[s][0], PAPER[s][0], avg[s][1], PAPER[s][1], avg[s][2], PAPER[s][2],
               avg[s][3]);
    for (int s = 0; s < 2; s++) {
        for (int m = 0; m < 3; m++) {
            double rel = avg[s][m] / PAPER[s][m];
            if (rel < 0.85 || rel > 1.15)
                fail_msg("%s %s: %.1f vs paper %.0f", s ? "torus" : "ball", METHODS[m], avg[s][m], PAPER[s][m]);
        }
        double ours = avg[s][0] / avg[s][2], theirs = PAPER[s][0] / PAPER[s][2];
        assert_true(ours > 0.95 * theirs && ours < 1.05 * theirs);
        assert_true(avg[s][2] < avg[s][0]);
        assert_true(avg[s][0] < avg[s][1]);
        assert_true(avg[s][3] == avg[s][2]); /* (e) and (e2) have 6 triangles each */
    }
}

int main(void)
{
    const struct CMUnitTest tests[] = {cmocka_unit_test(test_table1)};
    return cmocka_run_group_tests(tests, NULL, NULL);
}
