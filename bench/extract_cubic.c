/* `fccmesh-bench extract --lattice cubic [--n N] [--reps R]`: sharp and dmc on an N^3 cubic
 * volume (default 256: a torus and a box), points/s and triangles, with the time ratio to
 * VTK's vtkDiscreteFlyingEdges3D on the same labels when VTK is built in. One JSON line per
 * method: method, points, points_per_s, triangles, triangles_per_s, vs_flying_edges, ms. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "bench/benchlib.h"
#include "base/clock.h"
#include "bench/vtk_peer.h"
#include "march/extractor.h"
#include "sim/shape.h"

int bench_extract_cubic(int argc, char **argv)
{
    int n = 256, reps = 3;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--n") && i + 1 < argc)
            n = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--reps") && i + 1 < argc)
            reps = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--lattice") && i + 1 < argc)
            i++;
    }
    if (n < 16 || n > 1024 || reps < 1) {
        fprintf(stderr, "extract --lattice cubic: --n must be 16..1024, --reps >= 1\n");
        return 2;
    }
    grid_t *g = grid_new(LATTICE_CUBIC, NULL);
    if (!g)
        return 1;
    int lo[3] = {0, 0, 0}, hi[3] = {n, n, n};
    shape tor = {.kind = SHAPE_TORUS, .c = {0.5 * n, 0.5 * n, 0.4 * n}, .R = 0.3 * n, .r = 0.1 * n};
    shape box = {.kind = SHAPE_BOX, .c = {0.5 * n, 0.5 * n, 0.8 * n}, .R = 0.12 * n};
    if (shape_digitise(g, &tor, lo, hi, 0, NULL) < 0 || shape_digitise(g, &box, lo, hi, 0, NULL) < 0) {
        grid_free(g);
        return 1;
    }
    uint8_t *labels = malloc((size_t)n * n * n);
    if (!labels) {
        grid_free(g);
        return 1;
    }
    grid_gather(g, lo, hi, labels);
    size_t fe_tris = 0;
    double fe_s = vtk_peer_available() ? vtk_discrete_flying_edges_s(labels, n, n, n, reps, &fe_tris) : -1;
    free(labels);
    uint64_t points = (uint64_t)n * n * n;
    if (fe_s > 0)
        printf("{\"bench\":\"extract\",\"lattice\":\"cubic\",\"method\":\"vtk_discrete_flying_edges\",\"points\":%llu,"
               "\"points_per_s\":%.0f,\"triangles\":%zu,\"triangles_per_s\":%.0f,\"ms\":%.2f}\n",
               (unsigned long long)points, points / fe_s, fe_tris, fe_tris / fe_s, fe_s * 1e3);
    const char *names[2] = {"sharp", "dmc"};
    int rc = 0;
    for (int m = 0; m < 2 && !rc; m++) {
        const extractor *ex = extractor_find(names[m]);
        if (!ex) {
            fprintf(stderr, "extract: method %s not registered\n", names[m]);
            rc = 1;
            break;
        }
        double best = -1;
        size_t tris = 0;
        tri_soup s = {0};
        for (int r = 0; r < reps; r++) {
            soup_clear(&s);
            double t0 = fcc_now_s();
            if (ex->march_box(g, lo, hi, &s, NULL)) {
                rc = 1;
                break;
            }
            double t = fcc_now_s() - t0;
            if (best < 0 || t < best)
                best = t;
            tris = s.n;
        }
        soup_free(&s);
        if (rc)
            break;
        printf("{\"bench\":\"extract\",\"lattice\":\"cubic\",\"method\":\"%s\",\"points\":%llu,\"points_per_s\":%.0f,"
               "\"triangles\":%zu,\"triangles_per_s\":%.0f,",
               names[m], (unsigned long long)points, points / best, tris, tris / best);
        if (fe_s > 0)
            printf("\"vs_flying_edges\":%.3f,", best / fe_s);
        else
            printf("\"vs_flying_edges\":null,");
        printf("\"ms\":%.2f}\n", best * 1e3);
    }
    grid_free(g);
    return rc;
}
