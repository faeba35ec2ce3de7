/* fccmesh-bench extract [--points N] [--method M] [--reps K] [--lattice fcc|cubic]
 *
 * fcc: a grid of n^3 positions (n = ceil(cbrt(2N)), at least N lattice points; N defaults to
 * 2^24) holds a torus (major 0.3 n, tube 0.1 n; free space marked, as a sensor grid would
 * have it). Per method (all four unless --method): the best of K marches of the whole box
 * into a triangle soup (extractor march_box, one thread), points/s, triangles/s, the time
 * over a memcpy of the box's occupancy bytes (one per position) in the same run, and the
 * time over VTK's vtkFlyingEdges3D (float signed distance, iso 0) and
 * vtkDiscreteFlyingEdges3D (labels) on a cubic volume of the same torus with the same number
 * of samples (m^3, m = round(cbrt(points))); null when VTK is not built in. ms_canonical is
 * the extra time to weld the soup into a canonical mesh (mesh_from_soup), reported apart.
 * ms_welded: the best of K march_box_mesh calls, each with a fresh scratch (march + the
 * element-welded indexed mesh a caller gets, no sort; march/fcc/fcc_weld.h), and
 * vs_flying_edges_welded its ratio to vtkFlyingEdges3D (which also outputs an indexed mesh).
 * One JSON object per line. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "bench/benchlib.h"
#include "base/clock.h"
#include "bench/vtk_peer.h"
#include "march/extractor.h"
#include "sim/shape.h"

static int usage(void)
{
    fprintf(stderr, "usage: fccmesh-bench extract [--points N] [--method delaunay|tetra|rd|rd-e2] [--reps K] "
                    "[--lattice fcc|cubic]\n");
    return 2;
}

static int parse_long(const char *s, long lo, long hi, long *out)
{
    char *e;
    long v = strtol(s, &e, 10);
    if (!*s || *e || v < lo || v > hi)
        return -1;
    *out = v;
    return 0;
}

static void fmt_ratio(char *buf, size_t n, double num, double den)
{
    if (num > 0 && den > 0)
        snprintf(buf, n, "%.4f", num / den);
    else
        snprintf(buf, n, "null");
}

static void fmt_ms(char *buf, size_t n, double s)
{
    if (s > 0)
        snprintf(buf, n, "%.3f", 1e3 * s);
    else
        snprintf(buf, n, "null");
}

int bench_extract(int argc, char **argv)
{
    long points = 1L << 24, reps = 5;
    const char *method = NULL;
    for (int i = 1; i < argc; i += 2) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!strcmp(a, "--points") && v) {
            if (parse_long(v, 1000, 1L << 30, &points))
                return usage();
        } else if (!strcmp(a, "--reps") && v) {
            if (parse_long(v, 1, 1000, &reps))
                return usage();
        } else if (!strcmp(a, "--method") && v) {
            const extractor *ex = extractor_find(v);
            if (!ex || ex->lattice != LATTICE_FCC)
                return usage();
            method = v;
        } else if (!strcmp(a, "--lattice") && v) {
            if (!strcmp(v, "cubic")) {
                int bench_extract_cubic(int, char **); /* bench/extract_cubic.c */
                return bench_extract_cubic(argc, argv);
            }
            if (strcmp(v, "fcc"))
                return usage();
        } else
            return usage();
    }

    int n = (int)ceil(cbrt(2.0 * (double)points));
    while ((long long)n * n * n / 2 < points)
        n++;
    grid_t *g = grid_new(LATTICE_FCC, NULL);
    if (!g)
        return 1;
    shape tor = {SHAPE_TORUS, {n / 2.0 + 0.31, n / 2.0 - 0.17, n / 2.0 + 0.23}, 0.3 * n, 0.1 * n};
    int lo[3] = {0, 0, 0}, hi[3] = {n, n, n};
    if (shape_digitise(g, &tor, lo, hi, 1, NULL) < 0) {
        fprintf(stderr, "fccmesh-bench extract: out of memory\n");
        grid_free(g);
        return 1;
    }
    long long npts = 0;
    for (int z = 0; z < n; z++)
        for (int y = 0; y < n; y++)
            npts += (n + ((y + z) & 1 ? 0 : 1)) / 2;
    size_t occ_bytes = (size_t)n * n * n;
    double t_memcpy = bench_memcpy_s(occ_bytes, (int)reps);

    /* the cubic peer volume: m^3 samples of the same torus, scaled */
    int m = (int)lround(cbrt((double)npts));
    double fe_s = -1, dfe_s = -1;
    size_t fe_tris = 0, dfe_tris = 0;
    if (vtk_peer_available()) {
        size_t nv = (size_t)m * m * m;
        float *vol = malloc(nv * sizeof *vol);
        uint8_t *lab = malloc(nv);
        if (vol && lab) {
            shape ct = {SHAPE_TORUS, {m / 2.0 + 0.31, m / 2.0 - 0.17, m / 2.0 + 0.23}, 0.3 * m, 0.1 * m};
            size_t i = 0;
            for (int z = 0; z < m; z++)
                for (int y = 0; y < m; y++)
                    for (int x = 0; x < m; x++, i++) {
                        double w[3] = {x, y, z};
                        double d = shape_sdf(&ct, w);
                        vol[i] = (float)d;
                        lab[i] = d < 0;
                    }
            fe_s = vtk_flying_edges_s(vol, m, m, m, 0.0, (int)reps, &fe_tris);
            dfe_s = vtk_discrete_flying_edges_s(lab, m, m, m, (int)reps, &dfe_tris);
        }
        free(vol);
        free(lab);
    }

    int rc = 0;
    for (size_t k = 0; k < extractor_count(); k++) {
        const extractor *ex = extractor_at(k);
        if (ex->lattice != LATTICE_FCC || (method && strcmp(method, ex->name)))
            continue;
        tri_soup s = {0};
        double best = 1e30;
        march_stats st = {0};
        for (int r = 0; r < reps; r++) {
            soup_clear(&s);
            march_stats one = {0};
            double t0 = fcc_now_s();
            if (ex->march_box(g, lo, hi, &s, &one)) {
                fprintf(stderr, "fccmesh-bench extract: %s: out of memory\n", ex->name);
                rc = 1;
                break;
            }
            double dt = fcc_now_s() - t0;
            if (dt < best)
                best = dt;
            st = one;
        }
        if (rc) {
            soup_free(&s);
            break;
        }
        mesh me;
        double t0 = fcc_now_s();
        if (mesh_from_soup(&me, &s)) {
            soup_free(&s);
            rc = 1;
            break;
        }
        double t_canon = fcc_now_s() - t0;
        mesh_free(&me);
        double best_w = 1e30;
        uint32_t welded_nt = 0, welded_nv = 0;
        for (int r = 0; r < reps && !rc; r++) {
            mesh wm;
            double t1 = fcc_now_s();
            march_scratch *sc = march_scratch_new();
            if (!sc || march_box_mesh(ex, g, lo, hi, sc, &wm, NULL)) {
                march_scratch_free(sc);
                rc = 1;
                break;
            }
            march_scratch_free(sc);
            double dt = fcc_now_s() - t1;
            if (dt < best_w)
                best_w = dt;
            welded_nt = wm.nt;
            welded_nv = wm.nv;
            mesh_free(&wm);
        }
        if (rc) {
            soup_free(&s);
            break;
        }
        char vm[32], vfe[32], vdfe[32], fems[32], dfems[32], vfew[32];
        fmt_ratio(vfew, sizeof vfew, best_w, fe_s);
        fmt_ratio(vm, sizeof vm, best, t_memcpy);
        fmt_ratio(vfe, sizeof vfe, best, fe_s);
        fmt_ratio(vdfe, sizeof vdfe, best, dfe_s);
        fmt_ms(fems, sizeof fems, fe_s);
        fmt_ms(dfems, sizeof dfems, dfe_s);
        printf("{\"bench\":\"extract\",\"lattice\":\"fcc\",\"method\":\"%s\",\"points\":%lld,\"positions\":%zu,"
               "\"reps\":%ld,\"ms\":%.3f,\"points_per_s\":%.4g,\"triangles\":%zu,\"triangles_per_s\":%.4g,"
               "\"mixed_cells\":%llu,\"ms_canonical\":%.3f,\"ms_welded\":%.3f,\"welded_triangles\":%u,"
               "\"welded_vertices\":%u,\"memcpy_ms\":%.3f,\"vs_memcpy\":%s,"
               "\"cubic_samples\":%lld,\"flying_edges_ms\":%s,\"flying_edges_triangles\":%zu,\"vs_flying_edges\":%s,"
               "\"discrete_flying_edges_ms\":%s,\"discrete_flying_edges_triangles\":%zu,"
               "\"vs_discrete_flying_edges\":%s,\"vs_flying_edges_welded\":%s}\n",
               ex->name, npts, occ_bytes, reps, 1e3 * best, (double)npts / best, s.n, (double)s.n / best,
               (unsigned long long)st.cells, 1e3 * t_canon, 1e3 * best_w, welded_nt, welded_nv, 1e3 * t_memcpy, vm, (long long)m * m * m, fems, fe_tris,
               vfe, dfems, dfe_tris, vdfe, vfew);
        fflush(stdout);
        soup_free(&s);
    }
    grid_free(g);
    return rc;
}
