/* Slice integration: the sim scanner's layers of a solid, integrated, rebuild exactly the grid
 * shape_digitise builds for the same shape and lattice (what fccmesh-extract --shape does). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "drivers/source.h"
#include "grid/integrate.h"
#include "sim/scene.h"
#include "sim/slice_scanner.h"

/* Integrate every layer of `uri` into a new grid. */
static grid_t *integrate_uri(const char *uri, lattice_kind kind, double spacing, uint64_t *frames)
{
    char err[256];
    source *s = source_open(uri, err, sizeof err);
    if (!s)
        fail_msg("%s", err);
    lattice_xf xf;
    xf_identity(&xf);
    xf.s = spacing;
    grid_t *g = grid_new(kind, &xf);
    integrate_opts o;
    integrate_default_opts(&o, spacing);
    integrator *it = integrator_new(&o);
    frame f;
    int r;
    while ((r = source_next(s, &f, 1000)) == 1)
        if (integrate_frame(it, g, &f, NULL, NULL, err, sizeof err))
            fail_msg("%s", err);
    assert_int_equal(r, SOURCE_EOF);
    *frames = s->c.frames;
    integrator_free(it);
    source_close(s);
    return g;
}

/* The reference: shape_digitise of the scene's shape over a box well beyond the scanner's. */
static grid_t *digitised(const char *scene, lattice_kind kind, double spacing, int lo[3], int hi[3])
{
    char err[128];
    sim_scene sc;
    assert_int_equal(sim_scene_make(&sc, scene, NULL, err, sizeof err), 0);
    shape sh;
    assert_int_equal(sim_scene_shape(&sc, &sh), 0);
    lattice_xf xf;
    xf_identity(&xf);
    xf.s = spacing;
    sim_slicer sl;
    assert_int_equal(sim_slicer_init(&sl, &sc, kind, &xf), 0);
    for (int a = 0; a < 3; a++)
        lo[a] = sl.lo[a], hi[a] = sl.hi[a];
    grid_t *g = grid_new(kind, &xf);
    int blo[3] = {lo[0] - 5, lo[1] - 5, lo[2] - 5}, bhi[3] = {hi[0] + 5, hi[1] + 5, hi[2] + 5};
    assert_true(shape_digitise(g, &sh, blo, bhi, 0, NULL) > 0);
    return g;
}

static void compare(const char *scene, lattice_kind kind, double spacing, const char *format)
{
    char uri[256];
    snprintf(uri, sizeof uri, "sim:scene=%s,mode=slices,fps=0,spacing=%g,lattice=%s,format=%s", scene, spacing,
             lattice_name(kind), format);
    uint64_t frames;
    grid_t *a = integrate_uri(uri, kind, spacing, &frames);
    int lo[3], hi[3];
    grid_t *b = digitised(scene, kind, spacing, lo, hi);
    assert_int_equal(frames, (uint64_t)(hi[2] - lo[2]));
    /* same occupied set: equal counts, and every occupied point of the reference is occupied
     * in the integrated grid (so nothing extra either) */
    uint64_t na = grid_count_occupied(a), nb = grid_count_occupied(b);
    assert_true(nb > 100);
    assert_int_equal(na, nb);
    int dim[3] = {hi[0] - lo[0] + 10, hi[1] - lo[1] + 10, hi[2] - lo[2] + 10};
    int blo[3] = {lo[0] - 5, lo[1] - 5, lo[2] - 5};
    size_t n = (size_t)dim[0] * dim[1] * dim[2];
    uint8_t *oa = malloc(n), *ob = malloc(n);
    grid_gather(a, blo, dim, oa);
    grid_gather(b, blo, dim, ob);
    assert_memory_equal(oa, ob, n);
    /* and the log-odds written equal shape_digitise's with mark_free over the scanned box */
    grid_t *c = grid_new(kind, grid_xf(b));
    sim_scene sc;
    char err[64];
    shape sh;
    sim_scene_make(&sc, scene, NULL, err, sizeof err);
    sim_scene_shape(&sc, &sh);
    shape_digitise(c, &sh, lo, hi, 1, NULL);
    for (int z = lo[2]; z < hi[2]; z++)
        for (int y = lo[1]; y < hi[1]; y++)
            for (int x = lo[0]; x < hi[0]; x++)
                if (grid_get(a, x, y, z) != grid_get(c, x, y, z))
                    fail_msg("log-odds differ at (%d,%d,%d): %d vs %d", x, y, z, grid_get(a, x, y, z),
                             grid_get(c, x, y, z));
    free(oa);
    free(ob);
    grid_free(a);
    grid_free(b);
    grid_free(c);
}

static void torus_fcc_grey(void **st) { (void)st; compare("torus", LATTICE_FCC, 0.02, "grey"); }
static void torus_fcc_y16(void **st) { (void)st; compare("torus", LATTICE_FCC, 0.03, "y16"); }
static void torus_cubic(void **st) { (void)st; compare("torus", LATTICE_CUBIC, 0.03, "grey"); }
static void genus2_fcc(void **st) { (void)st; compare("genus2", LATTICE_FCC, 0.03, "grey"); }

/* Flips reported by slice integration are exactly the object points (grid starts empty). */
static void slice_flips(void **st)
{
    (void)st;
    char err[256];
    source *s = source_open("sim:scene=ball,mode=slices,fps=0,spacing=0.05", err, sizeof err);
    assert_non_null(s);
    lattice_xf xf;
    xf_identity(&xf);
    xf.s = 0.05;
    grid_t *g = grid_new(LATTICE_FCC, &xf);
    integrator *it = integrator_new(NULL);
    flip_list fl = {0};
    integrate_stats is = {0};
    frame f;
    while (source_next(s, &f, 1000) == 1)
        assert_int_equal(integrate_frame(it, g, &f, &fl, &is, err, sizeof err), 0);
    assert_int_equal(fl.n, grid_count_occupied(g));
    assert_int_equal(is.flips, fl.n);
    for (size_t i = 0; i < fl.n; i++)
        assert_true(grid_occupied(g, fl.p[i].x, fl.p[i].y, fl.p[i].z));
    flip_list_free(&fl);
    integrator_free(it);
    grid_free(g);
    source_close(s);
}

/* A slice whose pose is not an integer lattice map is refused with a message. */
static void slice_bad_pose(void **st)
{
    (void)st;
    uint8_t px[4] = {255, 255, 255, 255};
    frame f = {.format = FRAME_GREY, .width = 2, .height = 2, .stride = 2, .data = px, .size = 4, .threshold = 1};
    f.pose.R[0] = f.pose.R[4] = f.pose.R[8] = 1;
    f.pose.t[0] = 0.5;
    grid_t *g = grid_new(LATTICE_FCC, NULL);
    integrator *it = integrator_new(NULL);
    char err[128] = "";
    assert_int_equal(integrate_frame(it, g, &f, NULL, NULL, err, sizeof err), -1);
    assert_non_null(strstr(err, "integral"));
    f.pose.t[0] = 0;
    f.size = 3; /* buffer too small */
    assert_int_equal(integrate_frame(it, g, &f, NULL, NULL, err, sizeof err), -1);
    f.size = 4;
    assert_int_equal(integrate_frame(it, g, &f, NULL, NULL, err, sizeof err), 0);
    assert_int_equal(grid_count_occupied(g), 2); /* (0,0,0) and (1,1,0) */
    integrator_free(it);
    grid_free(g);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(torus_fcc_grey), cmocka_unit_test(torus_fcc_y16), cmocka_unit_test(torus_cubic),
        cmocka_unit_test(genus2_fcc),     cmocka_unit_test(slice_flips),   cmocka_unit_test(slice_bad_pose),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
