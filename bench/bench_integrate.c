/* fccmesh-bench integrate: depth frames of the simulated room (4 m x 4 m x 3 m) into an fcc
 * grid at 1 cm spacing, one core. Frames are rendered first (not timed), then integrated:
 *   pass "first":  into an empty grid (block allocation included)
 *   pass "steady": the same frames again into the filled grid (the live steady state)
 *   pass "steady_no_carve": steady, without updating existing occupied blocks in view
 * One JSON line per pass: ms_per_frame (wall), cpu_ms_per_frame (this thread), points_per_s
 * (lattice points updated), frames,
 * blocks (visited per frame), blocks_total, flips (per frame), target_ms 33.
 * Options: --frames N (8) --width W (640) --height H (480) --spacing S (0.01) --noise M (0.005)
 *          --orbit N (frames per camera turn, 240: 30 fps video at 8 s per turn)
 *          --edge-filter 0|on|METRES (0: the depth edge filter, as the source key edge_filter=) */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "bench/benchlib.h"
#include "base/clock.h"
#include "drivers/source.h"
#include "grid/integrate.h"

/* this thread's CPU seconds: robust when other processes share the cores */
static double cpu_now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

static int run_pass(const char *name, grid_t *g, const integrate_opts *o, bench_frame *fr, int n, int W, int H, double s)
{
    integrator *it = integrator_new(o);
    flip_list fl = {0};
    integrate_stats st = {0};
    char err[256];
    double t0 = fcc_now_s(), c0 = cpu_now_s();
    for (int i = 0; i < n; i++) {
        flip_list_clear(&fl);
        if (integrate_frame(it, g, &fr[i].f, &fl, &st, err, sizeof err)) {
            fprintf(stderr, "integrate: %s\n", err);
            return -1;
        }
    }
    double t = fcc_now_s() - t0, ct = cpu_now_s() - c0;
    printf("{\"bench\":\"integrate\",\"pass\":\"%s\",\"width\":%d,\"height\":%d,\"spacing\":%g,\"frames\":%d,"
           "\"ms_per_frame\":%.3f,\"cpu_ms_per_frame\":%.3f,\"points_per_s\":%.4g,\"points_per_frame\":%.0f,\"blocks\":%.1f,"
           "\"blocks_free\":%.1f,\"blocks_skipped\":%.1f,\"blocks_new\":%llu,\"blocks_total\":%zu,\"flips\":%.1f,\"pixels_per_frame\":%.0f,\"edge_pixels_per_frame\":%.0f,\"target_ms\":33}\n",
           name, W, H, s, n, 1e3 * t / n, 1e3 * ct / n, (double)st.points / t, (double)st.points / n, (double)st.blocks / n,
           (double)st.blocks_free / n, (double)st.blocks_skipped / n, (unsigned long long)st.blocks_new, grid_block_count(g), (double)st.flips / n, (double)st.pixels / n,
           (double)st.edge_pixels / n);
    fflush(stdout);
    flip_list_free(&fl);
    integrator_free(it);
    return 0;
}

int bench_integrate(int argc, char **argv)
{
    int n = 8, W = 640, H = 480, orbit = 240;
    double s = 0.01, noise = 0.005, edge = 0;
    for (int i = 1; i < argc; i += 2) { /* every option takes a value */
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!v) {
            fprintf(stderr, "integrate: %s needs a value\n", a);
            return 2;
        }
        if (!strcmp(a, "--frames"))
            n = atoi(v);
        else if (!strcmp(a, "--width"))
            W = atoi(v);
        else if (!strcmp(a, "--height"))
            H = atoi(v);
        else if (!strcmp(a, "--spacing"))
            s = atof(v);
        else if (!strcmp(a, "--noise"))
            noise = atof(v);
        else if (!strcmp(a, "--orbit"))
            orbit = atoi(v);
        else if (!strcmp(a, "--edge-filter")) {
            char e[160];
            if (source_edge_filter_parse(v, &edge, e, sizeof e)) {
                fprintf(stderr, "integrate: %s\n", e);
                return 2;
            }
        }
        else {
            fprintf(stderr, "integrate: unknown option %s\n", a);
            return 2;
        }
    }
    if (n < 1 || W < 1 || H < 1 || s <= 0 || orbit < 1) {
        fprintf(stderr, "integrate: bad option values\n");
        return 2;
    }
    char uri[256], err[256];
    snprintf(uri, sizeof uri, "sim:scene=room,fps=0,width=%d,height=%d,noise=%g,orbit=%d,seed=3", W, H, noise, orbit);
    source *src = source_open(uri, err, sizeof err);
    if (!src) {
        fprintf(stderr, "integrate: %s\n", err);
        return 1;
    }
    double tr = fcc_now_s();
    bench_frame *fr = bench_hold_frames(src, n, "integrate");
    if (!fr)
        return 1;
    fprintf(stderr, "integrate: rendered %d frames in %.1f s (not timed)\n", n, fcc_now_s() - tr);
    lattice_xf xf;
    xf_identity(&xf);
    xf.s = s;
    grid_t *g = grid_new(LATTICE_FCC, &xf);
    if (src->has_volume) { /* the scene's working volume, as the daemon would use */
        int blo[3], bhi[3];
        grid_volume_from_world(g, src->volume, src->volume + 3, blo, bhi);
        if (grid_set_volume(g, blo, bhi, NULL)) {
            fprintf(stderr, "integrate: cannot create the working volume\n");
            return 1;
        }
    }
    source_close(src);
    integrate_opts o;
    integrate_default_opts(&o, s);
    o.edge_filter = edge;
    int rc = run_pass("first", g, &o, fr, n, W, H, s) || run_pass("steady", g, &o, fr, n, W, H, s);
    grid_free(g);
    bench_free_frames(fr, n);
    return rc ? 1 : 0;
}
