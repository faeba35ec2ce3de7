/* Depth integration on simulated orbits of a ball (R = 0.3 m, spacing s = 2 cm):
 *   noiseless: occupied points hug the sphere; the extracted surface is closed and its outer
 *   sheet lies within one lattice spacing of the true sphere; with noise, error falls as
 *   frames accumulate (same coverage: one orbit vs four). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "drivers/source.h"
#include "grid/integrate.h"
#include "march/extractor.h"
#include "march/mesh_topology.h"

#define S 0.02
#define BALL_R 0.3

static int sanitized(void) { return getenv("FCCMESH_SANITIZED") != NULL; }

/* Integrate `frames` frames of uri into g. */
static void run(grid_t *g, integrator *it, const char *uri, int frames)
{
    char err[256];
    source *s = source_open(uri, err, sizeof err);
    if (!s)
        fail_msg("%s", err);
    frame f;
    for (int i = 0; i < frames; i++) {
        assert_int_equal(source_next(s, &f, 5000), 1);
        if (integrate_frame(it, g, &f, NULL, NULL, err, sizeof err))
            fail_msg("%s", err);
    }
    source_close(s);
}

/* Two orbits (above and below the equator), `turns` turns of `per_turn` frames each. */
static grid_t *ball_grid(double noise, int per_turn, int turns, const integrate_opts *o)
{
    lattice_xf xf;
    xf_identity(&xf);
    xf.s = S;
    grid_t *g = grid_new(LATTICE_FCC, &xf);
    integrator *it = integrator_new(o);
    char uri[256];
    for (int h = 0; h < 2; h++) {
        snprintf(uri, sizeof uri,
                 "sim:scene=ball,radius=%g,fps=0,width=160,height=120,orbit=%d,orbit_radius=1.2,orbit_height=%g,"
                 "noise=%g,seed=%d",
                 BALL_R, per_turn, h ? -0.6 : 0.6, noise, 11 + h);
        run(g, it, uri, per_turn * turns);
    }
    integrator_free(it);
    return g;
}

static double radius_of(int x, int y, int z) { return S * sqrt((double)x * x + (double)y * y + (double)z * z); }

static void noiseless_opts(integrate_opts *o)
{
    integrate_default_opts(o, S);
    o->band = 0; /* the band biases the surface outwards by its width: none for exact data */
    o->thickness = 3 * S;
}

/* Occupancy: nothing occupied off the sphere's shell, and the points just inside it are. */
static void noiseless_occupancy(void **st)
{
    (void)st;
    integrate_opts o;
    noiseless_opts(&o);
    grid_t *g = ball_grid(0, 24, 1, &o);
    int n = (int)ceil(BALL_R / S) + 4, missing = 0, inside = 0;
    for (int z = -n; z <= n; z++)
        for (int y = -n; y <= n; y++)
            for (int x = -n; x <= n; x++) {
                if ((x + y + z) & 1)
                    continue;
                double r = radius_of(x, y, z);
                int occ = grid_occupied(g, x, y, z);
                /* tolerance: millimetre depths and nearest-pixel projection (footprint ~7 mm) */
                if (occ && (r > BALL_R + o.band + 0.25 * S || r < BALL_R - o.thickness - S))
                    fail_msg("(%d,%d,%d) at radius %.4f occupied", x, y, z, r);
                if (r < BALL_R - 0.1 * S && r > BALL_R - S) {
                    inside++;
                    missing += !occ;
                }
            }
    assert_true(inside > 500);
    if (missing)
        fail_msg("%d of %d points just inside the sphere not occupied", missing, inside);
    grid_free(g);
}

/* Misclassified points near the surface (|r - R| <= 2s, excluding the unobservable interior). */
static double shell_error(const grid_t *g, double thickness)
{
    int n = (int)ceil(BALL_R / S) + 4, bad = 0, total = 0;
    for (int z = -n; z <= n; z++)
        for (int y = -n; y <= n; y++)
            for (int x = -n; x <= n; x++) {
                if ((x + y + z) & 1)
                    continue;
                double r = radius_of(x, y, z);
                if (fabs(r - BALL_R) > 2 * S || r < BALL_R - thickness + S)
                    continue;
                total++;
                bad += grid_occupied(g, x, y, z) != (r < BALL_R);
            }
    return (double)bad / total;
}

static const extractor *fcc_extractor(void)
{
    const extractor *ex = extractor_find("rd");
    for (size_t i = 0; !ex && i < extractor_count(); i++)
        if (extractor_at(i)->lattice == LATTICE_FCC)
            ex = extractor_at(i);
    return ex;
}

/* Components of a mesh by shared vertices; comp[v] = root label. */
static int find(int *p, int a)
{
    while (p[a] != a)
        a = p[a] = p[p[a]];
    return a;
}

/* Mean and max radial distance to the sphere of the outer sheet's vertices (the component
 * holding the farthest vertex); inner sheets (the back of the observed shell) must lie
 * inside the ball. */
static void outer_sheet_error(const mesh *m, double *mean, double *max)
{
    if (!m->nv)
        fail_msg("empty mesh");
    int *p = calloc(m->nv, sizeof *p);
    assert_non_null(p);
    for (uint32_t i = 0; i < m->nv; i++)
        p[i] = (int)i;
    for (uint32_t t = 0; t < m->nt; t++) {
        int a = find(p, (int)m->t[t][0]);
        for (int k = 1; k < 3; k++) {
            int b = find(p, (int)m->t[t][k]);
            if (a != b)
                p[b] = a;
        }
    }
    uint32_t far = 0;
    double rfar = -1;
    double *r = malloc(m->nv * sizeof *r);
    for (uint32_t i = 0; i < m->nv; i++) {
        double q[3];
        vkey_to_lattice(m->v[i], q);
        r[i] = S * sqrt(q[0] * q[0] + q[1] * q[1] + q[2] * q[2]);
        if (r[i] > rfar)
            rfar = r[i], far = i;
    }
    int outer = find(p, (int)far);
    double sum = 0, mx = 0;
    int n = 0;
    for (uint32_t i = 0; i < m->nv; i++) {
        if (find(p, (int)i) == outer) {
            double e = fabs(r[i] - BALL_R);
            sum += e;
            mx = fmax(mx, e);
            n++;
        } else if (r[i] >= BALL_R)
            fail_msg("a vertex of an inner sheet lies outside the ball (radius %.4f)", r[i]);
    }
    *mean = sum / n;
    *max = mx;
    free(p);
    free(r);
}

static void noiseless_surface(void **st)
{
    (void)st;
    const extractor *ex = fcc_extractor();
    if (!ex)
        fail_msg("no fcc extractor is registered (march/extractors.c): cannot check the surface");
    integrate_opts o;
    noiseless_opts(&o);
    grid_t *g = ball_grid(0, 24, 1, &o);
    mesh m = {0};
    assert_int_equal(march_full(g, ex, &m, NULL), 0);
    mesh_topology t;
    assert_int_equal(mesh_topology_compute(&m, &t), 0);
    assert_true(t.triangles > 100);
    assert_int_equal(t.boundary_edges, 0);
    assert_true(t.oriented);
    double mean, max;
    outer_sheet_error(&m, &mean, &max);
    if (max > S)
        fail_msg("outer sheet vertex %.4f m from the sphere (spacing %.3f)", max, S);
    mesh_free(&m);
    grid_free(g);
}

static void noise_averages_out(void **st)
{
    (void)st;
    integrate_opts o;
    integrate_default_opts(&o, S);
    o.band = 0;     /* unbiased: the log-odds sum changes sign at the measured surface */
    o.hit = o.miss = 4;
    o.thickness = 3 * S;
    int per_turn = sanitized() ? 8 : 16;
    grid_t *few = ball_grid(S, per_turn, 1, &o);
    grid_t *many = ball_grid(S, per_turn, 4, &o);
    double e1 = shell_error(few, o.thickness), e4 = shell_error(many, o.thickness);
    print_message("shell misclassification: %.4f after 1 turn, %.4f after 4\n", e1, e4);
    assert_true(e4 < 0.8 * e1);
    const extractor *ex = fcc_extractor();
    if (!ex)
        fail_msg("no fcc extractor is registered (march/extractors.c): cannot check the surface error");
    mesh m1 = {0}, m4 = {0};
    assert_int_equal(march_full(few, ex, &m1, NULL), 0);
    assert_int_equal(march_full(many, ex, &m4, NULL), 0);
    double mean1, mean4, max1, max4;
    outer_sheet_error(&m1, &mean1, &max1);
    outer_sheet_error(&m4, &mean4, &max4);
    print_message("outer sheet mean error: %.4f m after 1 turn, %.4f after 4\n", mean1, mean4);
    assert_true(mean4 < mean1);
    mesh_free(&m1);
    mesh_free(&m4);
    grid_free(few);
    grid_free(many);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(noiseless_occupancy),
        cmocka_unit_test(noise_averages_out),
        cmocka_unit_test(noiseless_surface),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
