/* fccmesh-bench scaling [--frames N] [--width W] [--height H] [--spacing S] [--method M]
 * The live pipeline (depth frames of the simulated torus scene integrated into an fcc grid,
 * dirty blocks re-marched) at 1, 2 and 4 threads (those the machine has): one JSON line per
 * thread count with threads, integrate_ms, march_ms, total_ms (wall, per frame), speedup
 * (one thread's total / this one's, same run, same frames) and identical (the deltas' digest
 * equals one thread's). Frames are rendered first, not timed. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "bench/benchlib.h"
#include "base/clock.h"
#include "drivers/source.h"
#include "grid/integrate.h"
#include "grid/task_pool.h"
#include "march/incremental.h"

static uint64_t fnv(uint64_t h, const void *p, size_t n)
{
    const unsigned char *c = p;
    for (size_t i = 0; i < n; i++)
        h = (h ^ c[i]) * 1099511628211ULL;
    return h;
}

static int run(const extractor *ex, const double vol[6], int has_vol, double s, bench_frame *fr, int n, int threads,
               double *integ_ms, double *march_ms, uint64_t *digest, double *blocks)
{
    lattice_xf xf;
    xf_identity(&xf);
    xf.s = s;
    grid_t *g = grid_new(LATTICE_FCC, &xf);
    flip_list fl = {0};
    if (has_vol) {
        int blo[3], bhi[3];
        grid_volume_from_world(g, vol, vol + 3, blo, bhi);
        if (grid_set_volume(g, blo, bhi, &fl))
            return -1;
    }
    grid_set_min_weight(g, 1); /* the daemon's default (--min-weight) */
    integrate_opts o;
    integrate_default_opts(&o, s);
    integrator *it = integrator_new(&o);
    mesher *m = mesher_new(g, ex, 1);
    task_pool *pool = task_pool_new(threads);
    if (!it || !m || !pool)
        return -1;
    integrator_set_pool(it, pool);
    if (mesher_set_pool(m, pool))
        return -1;
    mesher_note_flips(m, &fl);
    mesh_delta d = {0};
    mesher_march(m, &d);
    uint64_t h = 14695981039346656037ULL;
    double ti = 0, tm = 0, nb = 0;
    char err[256];
    for (int i = 0; i < n; i++) {
        flip_list_clear(&fl);
        double t0 = fcc_now_s();
        if (integrate_frame(it, g, &fr[i].f, &fl, NULL, err, sizeof err)) {
            fprintf(stderr, "scaling: %s\n", err);
            return -1;
        }
        double t1 = fcc_now_s();
        uint64_t b0 = mesher_get_stats(m)->blocks_marched;
        mesher_note_flips(m, &fl);
        mesher_march(m, &d);
        double t2 = fcc_now_s();
        ti += t1 - t0;
        tm += t2 - t1;
        nb += (double)(mesher_get_stats(m)->blocks_marched - b0);
        for (size_t k = 0; k < d.n; k++) {
            h = fnv(h, &d.u[k].id, sizeof d.u[k].id);
            h = fnv(h, d.u[k].m.v, d.u[k].m.nv * sizeof *d.u[k].m.v);
            h = fnv(h, d.u[k].m.t, d.u[k].m.nt * sizeof *d.u[k].m.t);
        }
    }
    *integ_ms = 1e3 * ti / n;
    *march_ms = 1e3 * tm / n;
    *digest = h;
    *blocks = nb / n;
    mesh_delta_free(&d);
    flip_list_free(&fl);
    mesher_free(m);
    integrator_free(it);
    task_pool_free(pool);
    grid_free(g);
    return 0;
}

int bench_scaling(int argc, char **argv)
{
    int n = 30, W = 320, H = 240;
    double s = 0.005;
    const char *method = "rd";
    for (int i = 1; i + 1 < argc; i += 2) {
        const char *a = argv[i], *v = argv[i + 1];
        if (!strcmp(a, "--frames"))
            n = atoi(v);
        else if (!strcmp(a, "--width"))
            W = atoi(v);
        else if (!strcmp(a, "--height"))
            H = atoi(v);
        else if (!strcmp(a, "--spacing"))
            s = atof(v);
        else if (!strcmp(a, "--method"))
            method = v;
        else {
            fprintf(stderr, "usage: fccmesh-bench scaling [--frames N] [--width W] [--height H] [--spacing S] [--method M]\n");
            return 2;
        }
    }
    const extractor *ex = extractor_find(method);
    if (n < 1 || W < 1 || H < 1 || s <= 0 || !ex || ex->lattice != LATTICE_FCC) {
        fprintf(stderr, "scaling: bad option values\n");
        return 2;
    }
    char uri[256], err[256];
    snprintf(uri, sizeof uri, "sim:scene=torus,mode=depth,fps=0,width=%d,height=%d,seed=3", W, H);
    source *src = source_open(uri, err, sizeof err);
    if (!src) {
        fprintf(stderr, "scaling: %s\n", err);
        return 1;
    }
    bench_frame *fr = bench_hold_frames(src, n, "scaling");
    if (!fr)
        return 1;
    double vol[6] = {0};
    int has_vol = src->has_volume;
    if (has_vol)
        memcpy(vol, src->volume, sizeof vol);
    source_close(src);
    int cores = task_pool_cores(), rc = 0;
    double total1 = 0;
    uint64_t d1 = 0;
    static const int counts[] = {1, 2, 4};
    for (int k = 0; k < 3 && !rc; k++) {
        int t = counts[k];
        if (t > 1 && t > cores)
            break;
        double im, mm, nb;
        uint64_t dg;
        if (run(ex, vol, has_vol, s, fr, n, t, &im, &mm, &dg, &nb)) {
            rc = 1;
            break;
        }
        if (t == 1) {
            total1 = im + mm;
            d1 = dg;
        }
        printf("{\"bench\":\"scaling\",\"method\":\"%s\",\"width\":%d,\"height\":%d,\"spacing\":%g,\"frames\":%d,"
               "\"cores\":%d,\"threads\":%d,\"integrate_ms\":%.3f,\"march_ms\":%.3f,\"total_ms\":%.3f,\"speedup\":%.2f,"
               "\"blocks_marched_per_frame\":%.1f,\"identical\":%s}\n",
               ex->name, W, H, s, n, cores, t, im, mm, im + mm, total1 / (im + mm), nb, dg == d1 ? "true" : "false");
        fflush(stdout);
    }
    bench_free_frames(fr, n);
    return rc;
}
