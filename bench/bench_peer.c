/* fccmesh-bench peer [--n N] [--reps R]: the VTK peer's own figures (bench/vtk_peer.h), so the
 * ratios of `fccmesh-bench extract` can be checked. On a ball of radius 0.4 n centred in an
 * n^3 volume (x fastest) it runs vtkFlyingEdges3D on the float distance field (iso = radius)
 * and vtkDiscreteFlyingEdges3D on the 0/1 labels (1 where distance < radius), one thread, and
 * prints one JSON line per filter: triangles, best Update() ms, a memcpy of the filter's input
 * bytes in the same run, and two checks of the count: triangles per unit of the ball's area
 * (about 3 for marching cubes) and euler_triangles = 2 V - 4, where V is the number of grid
 * edges whose two ends differ in label (one output vertex each): what a closed genus-0
 * triangle mesh with V vertices must have (V - E + F = 2, 3F = 2E). Exits 1 without VTK.
 *
 * --malloc keep: VTK allocates its work arrays afresh in every Update(), and glibc serves and
 * returns big blocks with mmap/munmap, so by default each run page-faults all of them anew (on
 * this machine about 3/4 of the n = 256 time). `keep` raises glibc's mmap and trim thresholds
 * (mallopt) before anything is allocated, so freed memory is reused and the best of reps is a
 * warm run; blocks above 32 MiB (glibc's cap; n > ~320) are still mmapped. Where mallopt is
 * refused (ASan's allocator) the lines say "malloc":"default". */
#include <errno.h>
#include <malloc.h>
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>

#include "bench/benchlib.h"
#include "bench/vtk_peer.h"

static int usage(void)
{
    fprintf(stderr, "usage: fccmesh-bench peer [--n N (4..1024, default 256)] [--reps R (1..1000, default 5)]"
                    " [--malloc default|keep]\n");
    return 2;
}

static int parse_int(const char *s, long lo, long hi, int *out)
{
    char *end;
    errno = 0;
    long v = strtol(s, &end, 10);
    if (errno || end == s || *end || v < lo || v > hi)
        return -1;
    *out = (int)v;
    return 0;
}

/* grid edges of the n^3 label volume whose two ends differ */
static size_t edge_crossings(const uint8_t *lab, int n)
{
    size_t c = 0, sy = (size_t)n, sz = (size_t)n * n;
    for (int z = 0; z < n; z++)
        for (int y = 0; y < n; y++)
            for (int x = 0; x < n; x++) {
                size_t i = z * sz + y * sy + x;
                c += (x + 1 < n && lab[i] != lab[i + 1]) + (y + 1 < n && lab[i] != lab[i + sy]) +
                     (z + 1 < n && lab[i] != lab[i + sz]);
            }
    return c;
}

static void print_line(const char *filter, int n, double r, size_t bytes, int reps, double s, size_t tris,
                       size_t crossings, const char *mem)
{
    double mc = bench_memcpy_s(bytes, reps);
    double area = 4.0 * M_PI * r * r;
    printf("{\"bench\":\"peer\",\"filter\":\"%s\",\"n\":%d,\"samples\":%zu,\"radius\":%.2f,"
           "\"triangles\":%zu,\"ms\":%.3f,\"samples_per_s\":%.4g,\"triangles_per_s\":%.4g,"
           "\"bytes\":%zu,\"memcpy_ms\":%.3f,\"vs_memcpy\":%.2f,\"triangles_per_area\":%.3f,"
           "\"euler_triangles\":%zu,\"malloc\":\"%s\",\"threads\":1}\n",
           filter, n, (size_t)n * n * n, r, tris, 1e3 * s, (double)n * n * n / s, (double)tris / s, bytes,
           1e3 * mc, mc > 0 ? s / mc : -1.0, (double)tris / area, crossings >= 2 ? 2 * crossings - 4 : 0, mem);
    fflush(stdout);
}

int bench_peer(int argc, char **argv)
{
    int n = 256, reps = 5;
    const char *mem = "default";
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--n") && i + 1 < argc) {
            if (parse_int(argv[++i], 4, 1024, &n))
                return usage();
        } else if (!strcmp(argv[i], "--reps") && i + 1 < argc) {
            if (parse_int(argv[++i], 1, 1000, &reps))
                return usage();
        } else if (!strcmp(argv[i], "--malloc") && i + 1 < argc) {
            mem = argv[++i];
            if (strcmp(mem, "default") && strcmp(mem, "keep"))
                return usage();
        } else {
            return usage();
        }
    }
    if (!strcmp(mem, "keep") && (!mallopt(M_MMAP_THRESHOLD, 32 << 20) || !mallopt(M_TRIM_THRESHOLD, INT32_MAX))) {
        fprintf(stderr, "fccmesh-bench peer: this malloc ignores mallopt (a sanitizer build?): --malloc default\n");
        mem = "default";
    }
    if (!vtk_peer_available()) {
        fprintf(stderr, "fccmesh-bench peer: built without VTK; install it with "
                        "FCCMESH_BOOTSTRAP_EXTRA=libvtk9-dev scripts/bootstrap and reconfigure\n");
        return 1;
    }
    size_t cnt = (size_t)n * n * n;
    float *vol = malloc(cnt * sizeof *vol);
    uint8_t *lab = malloc(cnt);
    if (!vol || !lab) {
        fprintf(stderr, "fccmesh-bench peer: out of memory for n = %d\n", n);
        free(vol);
        free(lab);
        return 1;
    }
    double c = 0.5 * (n - 1), r = 0.4 * n;
    for (int z = 0; z < n; z++)
        for (int y = 0; y < n; y++)
            for (int x = 0; x < n; x++) {
                size_t i = ((size_t)z * n + y) * n + x;
                double d = sqrt((x - c) * (x - c) + (y - c) * (y - c) + (z - c) * (z - c));
                vol[i] = (float)d;
                lab[i] = d < r;
            }
    size_t tris = 0, crossings = edge_crossings(lab, n);
    int rc = 0;
    double s = vtk_flying_edges_s(vol, n, n, n, r, reps, &tris);
    if (s < 0) {
        fprintf(stderr, "fccmesh-bench peer: vtkFlyingEdges3D failed\n");
        rc = 1;
    } else {
        print_line("vtkFlyingEdges3D", n, r, cnt * sizeof *vol, reps, s, tris, crossings, mem);
    }
    s = vtk_discrete_flying_edges_s(lab, n, n, n, reps, &tris);
    if (s < 0) {
        fprintf(stderr, "fccmesh-bench peer: vtkDiscreteFlyingEdges3D failed\n");
        rc = 1;
    } else {
        print_line("vtkDiscreteFlyingEdges3D", n, r, cnt, reps, s, tris, crossings, mem);
    }
    free(vol);
    free(lab);
    return rc;
}
