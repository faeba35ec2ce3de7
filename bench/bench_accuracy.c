/* fccmesh-bench accuracy: how close the fused depth mesh is to the true surface.
 *
 * Per case (scene x noise x spacing x path) the simulator renders the frames once (not
 * timed), they are integrated into an fcc grid (timed per frame) with the scene's working
 * volume, and every requested method marches the grid. Each mesh is measured against the
 * scene's exact signed distance: err_* over area-weighted samples of the mesh (|sdf| in
 * spacings), completeness = share of samples of the true surface within 2 spacings of the
 * mesh (room: only the surfaces facing its interior). Peer (optional, like VTK): Open3D's
 * ScalableTSDFVolume on the same frames through bench/peer/open3d_tsdf.py (Debian
 * python3-open3d), at voxel = spacing and at voxel = 1.26 spacing (equal point density:
 * the fcc lattice has one point per 2 s^3), sdf_trunc 4 voxels, measured the same way.
 *
 *   fccmesh-bench accuracy [--scenes ball,torus,genus2,room] [--noise 0,5] [--spacings 0.01,0.02]
 *       [--paths orbit,sphere] [--methods delaunay,tetra,rd] [--width 640 --height 480]
 *       [--frames N (orbit, default 120) --views N (sphere, default 60)] [--samples N]
 *       [--peer auto|on|off]
 * One JSON line per case and method. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include "bench/benchlib.h"
#include "drivers/record.h"
#include "drivers/source.h"
#include "grid/integrate.h"
#include "march/extractor.h"
#include "mesh/mesh_topology.h"
#include "sim/rng.h"
#include "sim/scene.h"

#ifndef FCCMESH_SOURCE_DIR
#define FCCMESH_SOURCE_DIR "."
#endif

typedef struct wmesh { /* a world-space triangle mesh */
    double *v;          /* 3 per vertex */
    uint32_t (*t)[3];
    size_t nv, nt;
} wmesh;

typedef struct accuracy {
    double mean, rms, p95, max, completeness, bias; /* bias: mean signed distance, + outside */
} accuracy;

static int cmp_d(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

/* ---- point to triangle distance (squared) ---------------------------------------------- */

static double dot3(const double *a, const double *b) { return a[0] * b[0] + a[1] * b[1] + a[2] * b[2]; }

static double seg_d2(const double *p, const double *a, const double *b)
{
    double ab[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, ap[3] = {p[0] - a[0], p[1] - a[1], p[2] - a[2]};
    double l = dot3(ab, ab), t = l > 0 ? dot3(ap, ab) / l : 0;
    t = t < 0 ? 0 : t > 1 ? 1 : t;
    double d[3] = {ap[0] - t * ab[0], ap[1] - t * ab[1], ap[2] - t * ab[2]};
    return dot3(d, d);
}

static double tri_d2(const double *p, const double *a, const double *b, const double *c)
{
    double e0[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e1[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
    double n[3] = {e0[1] * e1[2] - e0[2] * e1[1], e0[2] * e1[0] - e0[0] * e1[2], e0[0] * e1[1] - e0[1] * e1[0]};
    double nn = dot3(n, n);
    if (nn > 0) {
        double ap[3] = {p[0] - a[0], p[1] - a[1], p[2] - a[2]};
        double h = dot3(ap, n) / nn;
        double q[3] = {ap[0] - h * n[0], ap[1] - h * n[1], ap[2] - h * n[2]}; /* in-plane, relative to a */
        double d00 = dot3(e0, e0), d01 = dot3(e0, e1), d11 = dot3(e1, e1), d20 = dot3(q, e0), d21 = dot3(q, e1);
        double den = d00 * d11 - d01 * d01;
        double v = (d11 * d20 - d01 * d21) / den, w = (d00 * d21 - d01 * d20) / den;
        if (v >= 0 && w >= 0 && v + w <= 1)
            return h * h * nn;
    }
    return fmin(seg_d2(p, a, b), fmin(seg_d2(p, b, c), seg_d2(p, c, a)));
}

/* ---- a hash of triangles by cell ------------------------------------------------------- */

typedef struct tri_hash {
    double cell;
    uint64_t *key;   /* sorted cell keys, one per (cell, triangle) entry */
    uint32_t *tri;
    size_t n;
} tri_hash;

static uint64_t cell_key(int64_t x, int64_t y, int64_t z)
{
    return ((uint64_t)(x & 0x1fffff)) | ((uint64_t)(y & 0x1fffff) << 21) | ((uint64_t)(z & 0x1fffff) << 42);
}

typedef struct kt { uint64_t k; uint32_t t; } kt;
static int cmp_kt(const void *a, const void *b)
{
    const kt *x = a, *y = b;
    return x->k < y->k ? -1 : x->k > y->k ? 1 : (x->t > y->t) - (x->t < y->t);
}

static int hash_build(tri_hash *h, const wmesh *m, double cell)
{
    size_t cap = m->nt * 2 + 16, n = 0;
    kt *e = malloc(cap * sizeof *e);
    if (!e)
        return -1;
    for (size_t t = 0; t < m->nt; t++) {
        double lo[3] = {INFINITY, INFINITY, INFINITY}, hi[3] = {-INFINITY, -INFINITY, -INFINITY};
        for (int j = 0; j < 3; j++)
            for (int a = 0; a < 3; a++) {
                lo[a] = fmin(lo[a], m->v[3 * m->t[t][j] + a]);
                hi[a] = fmax(hi[a], m->v[3 * m->t[t][j] + a]);
            }
        int64_t l[3], u[3];
        for (int a = 0; a < 3; a++)
            l[a] = (int64_t)floor(lo[a] / cell), u[a] = (int64_t)floor(hi[a] / cell);
        for (int64_t z = l[2]; z <= u[2]; z++)
            for (int64_t y = l[1]; y <= u[1]; y++)
                for (int64_t x = l[0]; x <= u[0]; x++) {
                    if (n == cap) {
                        kt *g = realloc(e, (cap *= 2) * sizeof *e);
                        if (!g) {
                            free(e);
                            return -1;
                        }
                        e = g;
                    }
                    e[n++] = (kt){cell_key(x, y, z), (uint32_t)t};
                }
    }
    qsort(e, n, sizeof *e, cmp_kt);
    h->cell = cell;
    h->n = n;
    h->key = malloc((n ? n : 1) * sizeof *h->key);
    h->tri = malloc((n ? n : 1) * sizeof *h->tri);
    if (!h->key || !h->tri) {
        free(e);
        return -1;
    }
    for (size_t i = 0; i < n; i++)
        h->key[i] = e[i].k, h->tri[i] = e[i].t;
    free(e);
    return 0;
}

static void hash_free(tri_hash *h)
{
    free(h->key);
    free(h->tri);
}

/* Squared distance from p to the nearest triangle within one cell of p's cell (INFINITY if none). */
static double hash_nearest_d2(const tri_hash *h, const wmesh *m, const double p[3])
{
    double best = INFINITY;
    int64_t c[3] = {(int64_t)floor(p[0] / h->cell), (int64_t)floor(p[1] / h->cell), (int64_t)floor(p[2] / h->cell)};
    for (int dz = -1; dz <= 1; dz++)
        for (int dy = -1; dy <= 1; dy++)
            for (int dx = -1; dx <= 1; dx++) {
                uint64_t k = cell_key(c[0] + dx, c[1] + dy, c[2] + dz);
                size_t lo = 0, hi = h->n;
                while (lo < hi) {
                    size_t mid = (lo + hi) / 2;
                    if (h->key[mid] < k)
                        lo = mid + 1;
                    else
                        hi = mid;
                }
                for (size_t i = lo; i < h->n && h->key[i] == k; i++) {
                    const uint32_t *t = m->t[h->tri[i]];
                    best = fmin(best, tri_d2(p, m->v + 3 * t[0], m->v + 3 * t[1], m->v + 3 * t[2]));
                }
            }
    return best;
}

/* ---- the true surface ------------------------------------------------------------------ */

static int in_region(const sim_scene *sc, const double w[3])
{
    if (strcmp(sc->name, "room"))
        return 1;
    return fabs(w[0]) < 2 && fabs(w[1]) < 2 && w[2] > 0 && w[2] < 3; /* what faces the room's inside */
}

/* n points on the scene's surface, about uniform by area: uniform points of the band
 * |sdf| < band around it, projected onto it along the distance's gradient. */
static double *surface_samples(const sim_scene *sc, size_t n, double band, uint64_t seed, size_t *got)
{
    double *out = malloc(3 * n * sizeof *out);
    sim_rng r;
    sim_rng_seed(&r, seed, 3);
    size_t k = 0;
    for (uint64_t tries = 0; k < n && tries < 4000 * (uint64_t)n; tries++) {
        double p[3];
        for (int a = 0; a < 3; a++)
            p[a] = sc->lo[a] - band + (sc->hi[a] - sc->lo[a] + 2 * band) * sim_rng_uniform(&r);
        double d = sim_scene_sdf(sc, p, 0);
        if (fabs(d) >= band || !in_region(sc, p))
            continue;
        for (int it = 0; it < 3; it++) {
            double g[3], e = 1e-5;
            for (int a = 0; a < 3; a++) {
                double q[3] = {p[0], p[1], p[2]};
                q[a] += e;
                double dp = sim_scene_sdf(sc, q, 0);
                q[a] -= 2 * e;
                g[a] = (dp - sim_scene_sdf(sc, q, 0)) / (2 * e);
            }
            double gl = sqrt(dot3(g, g));
            if (!(gl > 0))
                break;
            d = sim_scene_sdf(sc, p, 0);
            for (int a = 0; a < 3; a++)
                p[a] -= d * g[a] / (gl * gl);
        }
        memcpy(out + 3 * k++, p, sizeof p);
    }
    *got = k;
    return out;
}

static int measure(const sim_scene *sc, const wmesh *m, double s, const double *truth, size_t ntruth, size_t nsamp,
                   accuracy *acc)
{
    memset(acc, 0, sizeof *acc);
    if (!m->nt) {
        acc->mean = acc->rms = acc->p95 = acc->max = INFINITY;
        return 0;
    }
    double *cdf = malloc(m->nt * sizeof *cdf), *err = malloc(nsamp * sizeof *err);
    if (!cdf || !err) {
        free(cdf);
        free(err);
        return -1;
    }
    double total = 0;
    for (size_t t = 0; t < m->nt; t++) {
        const double *a = m->v + 3 * m->t[t][0], *b = m->v + 3 * m->t[t][1], *c = m->v + 3 * m->t[t][2];
        double e0[3] = {b[0] - a[0], b[1] - a[1], b[2] - a[2]}, e1[3] = {c[0] - a[0], c[1] - a[1], c[2] - a[2]};
        double n[3] = {e0[1] * e1[2] - e0[2] * e1[1], e0[2] * e1[0] - e0[0] * e1[2], e0[0] * e1[1] - e0[1] * e1[0]};
        total += 0.5 * sqrt(dot3(n, n));
        cdf[t] = total;
    }
    sim_rng r;
    sim_rng_seed(&r, 17, 5);
    double sum = 0, sq = 0, mx = 0, sgn = 0;
    for (size_t i = 0; i < nsamp; i++) {
        double x = sim_rng_uniform(&r) * total;
        size_t lo = 0, hi = m->nt - 1;
        while (lo < hi) {
            size_t mid = (lo + hi) / 2;
            if (cdf[mid] < x)
                lo = mid + 1;
            else
                hi = mid;
        }
        double u = sim_rng_uniform(&r), v = sim_rng_uniform(&r);
        if (u + v > 1)
            u = 1 - u, v = 1 - v;
        const double *a = m->v + 3 * m->t[lo][0], *b = m->v + 3 * m->t[lo][1], *c = m->v + 3 * m->t[lo][2];
        double p[3];
        for (int k = 0; k < 3; k++)
            p[k] = a[k] + u * (b[k] - a[k]) + v * (c[k] - a[k]);
        double sd = sim_scene_sdf(sc, p, 0) / s, e = fabs(sd);
        sgn += sd;
        err[i] = e;
        sum += e;
        sq += e * e;
        mx = fmax(mx, e);
    }
    qsort(err, nsamp, sizeof *err, cmp_d);
    acc->mean = sum / (double)nsamp;
    acc->rms = sqrt(sq / (double)nsamp);
    acc->p95 = err[(size_t)(0.95 * (double)(nsamp - 1))];
    acc->max = mx;
    acc->bias = sgn / (double)nsamp;
    free(cdf);
    free(err);
    tri_hash h;
    if (hash_build(&h, m, 2 * s))
        return -1;
    size_t near = 0;
    for (size_t i = 0; i < ntruth; i++)
        near += hash_nearest_d2(&h, m, truth + 3 * i) <= 4 * s * s;
    acc->completeness = ntruth ? (double)near / (double)ntruth : 0;
    hash_free(&h);
    return 0;
}

/* ---- topology of a world mesh (for the peer): components, boundary edges ---------------- */

static uint32_t uf_find(uint32_t *p, uint32_t x)
{
    while (p[x] != x)
        x = p[x] = p[p[x]];
    return x;
}
static int cmp_u64(const void *a, const void *b)
{
    uint64_t x = *(const uint64_t *)a, y = *(const uint64_t *)b;
    return x < y ? -1 : x > y;
}

static void world_topology(const wmesh *m, uint32_t *components, uint64_t *boundary)
{
    uint32_t *p = malloc((m->nv ? m->nv : 1) * sizeof *p);
    uint8_t *used = calloc(m->nv ? m->nv : 1, 1);
    uint64_t *e = malloc((3 * m->nt + 1) * sizeof *e);
    for (uint32_t i = 0; i < m->nv; i++)
        p[i] = i;
    for (size_t t = 0; t < m->nt; t++)
        for (int j = 0; j < 3; j++) {
            uint32_t a = m->t[t][j], b = m->t[t][(j + 1) % 3];
            used[a] = 1;
            uint32_t ra = uf_find(p, a), rb = uf_find(p, b);
            if (ra != rb)
                p[ra] = rb;
            e[3 * t + (size_t)j] = a < b ? (uint64_t)a << 32 | b : (uint64_t)b << 32 | a;
        }
    uint32_t c = 0;
    for (uint32_t i = 0; i < m->nv; i++)
        c += used[i] && uf_find(p, i) == i;
    qsort(e, 3 * m->nt, sizeof *e, cmp_u64);
    uint64_t bnd = 0;
    for (size_t i = 0; i < 3 * m->nt;) {
        size_t j = i;
        while (j < 3 * m->nt && e[j] == e[i])
            j++;
        bnd += j - i == 1;
        i = j;
    }
    *components = c;
    *boundary = bnd;
    free(p);
    free(used);
    free(e);
}

/* binary little-endian PLY with float x,y,z (+ any other vertex floats) and uchar/int lists */
static int read_ply(const char *path, wmesh *m)
{
    memset(m, 0, sizeof *m);
    FILE *f = fopen(path, "rb");
    if (!f)
        return -1;
    char line[256];
    size_t nv = 0, nt = 0;
    int vprops = 0, in_vertex = 0, binary = 0, vbytes = 0, xyz_float = 1, xyz_bytes = 0;
    while (fgets(line, sizeof line, f)) {
        if (!strncmp(line, "format binary_little_endian", 27))
            binary = 1;
        else if (sscanf(line, "element vertex %zu", &nv) == 1)
            in_vertex = 1;
        else if (sscanf(line, "element face %zu", &nt) == 1)
            in_vertex = 0;
        else if (in_vertex && !strncmp(line, "property ", 9)) {
            int b = strstr(line, "double") ? 8 : strstr(line, "uchar") || strstr(line, "uint8") ? 1 : 4;
            if (vprops < 3) {
                if (b != 4 && b != 8)
                    xyz_float = 0;
                if (!xyz_bytes)
                    xyz_bytes = b;
                else if (xyz_bytes != b)
                    xyz_float = 0;
            }
            vbytes += b;
            vprops++;
        } else if (!strncmp(line, "end_header", 10))
            break;
    }
    if (!binary || !xyz_float || vprops < 3) {
        fclose(f);
        return -1;
    }
    m->v = malloc((nv ? nv : 1) * 3 * sizeof *m->v);
    m->t = malloc((nt ? nt : 1) * sizeof *m->t);
    unsigned char *rec = malloc((size_t)vbytes);
    int ok = m->v && m->t && rec;
    for (size_t i = 0; ok && i < nv; i++) {
        ok = fread(rec, 1, (size_t)vbytes, f) == (size_t)vbytes;
        for (int a = 0; ok && a < 3; a++) {
            if (xyz_bytes == 8) {
                double x;
                memcpy(&x, rec + 8 * a, 8);
                m->v[3 * i + (size_t)a] = x;
            } else {
                float x;
                memcpy(&x, rec + 4 * a, 4);
                m->v[3 * i + (size_t)a] = x;
            }
        }
    }
    for (size_t i = 0; ok && i < nt; i++) {
        unsigned char c;
        int32_t idx[3];
        ok = fread(&c, 1, 1, f) == 1 && c == 3 && fread(idx, 4, 3, f) == 3;
        for (int a = 0; ok && a < 3; a++) {
            ok = idx[a] >= 0 && (size_t)idx[a] < nv;
            m->t[i][a] = (uint32_t)idx[a];
        }
    }
    free(rec);
    fclose(f);
    m->nv = nv;
    m->nt = nt;
    return ok ? 0 : -1;
}

static void wmesh_free(wmesh *m)
{
    free(m->v);
    free(m->t);
}

static int to_world(const grid_t *g, const mesh *in, wmesh *out)
{
    out->nv = in->nv;
    out->nt = in->nt;
    out->v = malloc((in->nv ? in->nv : 1) * 3 * sizeof *out->v);
    out->t = malloc((in->nt ? in->nt : 1) * sizeof *out->t);
    if (!out->v || !out->t)
        return -1;
    for (uint32_t i = 0; i < in->nv; i++) {
        double p[3];
        vkey_to_lattice(in->v[i], p);
        xf_to_world(grid_xf(g), p, out->v + 3 * i);
    }
    memcpy(out->t, in->t, in->nt * sizeof *out->t);
    return 0;
}

/* ---- one case ---------------------------------------------------------------------------- */

/* The sim URI of a scan: n frames on a path (sphere: n views; orbit: n per turn; turntable:
 * its default three rings share the n frames). */
static void scan_uri(char *uri, size_t len, const char *scene, const char *path, int n, int width, int height,
                     double noise_mm)
{
    int k = !strcmp(path, "turntable") ? (n / 3 > 0 ? n / 3 : 1) : n;
    snprintf(uri, len, "sim:scene=%s,fps=0,frames=%d,width=%d,height=%d,noise=%g,seed=5,path=%s,%s=%d", scene, n,
             width, height, noise_mm / 1000, path, strcmp(path, "sphere") ? "orbit" : "views", k);
}

/* An fcc grid of spacing s with the source's working volume and min weight 2 (the daemon's
 * default); NULL if the source suggests no volume. */
static grid_t *scan_grid(const source *src, double s)
{
    if (!src->has_volume)
        return NULL;
    lattice_xf xf;
    xf_identity(&xf);
    xf.s = s;
    grid_t *g = grid_new(LATTICE_FCC, &xf);
    if (!g)
        return NULL;
    grid_set_min_weight(g, 2);
    int blo[3], bhi[3];
    grid_volume_from_world(g, src->volume, src->volume + 3, blo, bhi);
    if (grid_set_volume(g, blo, bhi, NULL)) {
        grid_free(g);
        return NULL;
    }
    return g;
}

typedef struct opts {
    int width, height, frames, views, peer;
    size_t samples;
} opts;

typedef struct peer_result {
    int ok;
    accuracy acc;
    uint32_t components;
    uint64_t boundary;
    double integrate_ms;
} peer_result;

static int have_open3d(void)
{
    return system("/usr/bin/python3 -c 'import open3d' >/dev/null 2>&1") == 0;
}

static void run_peer(const char *rec, double voxel, const sim_scene *sc, double s, const double *truth, size_t nt,
                     const opts *o, peer_result *pr)
{
    memset(pr, 0, sizeof *pr);
    char ply[300], cmd[1200];
    snprintf(ply, sizeof ply, "%s.o3d.ply", rec);
    snprintf(cmd, sizeof cmd,
             "/usr/bin/python3 %s/bench/peer/open3d_tsdf.py --recording %s --out %s --voxel %.9g --sdf-trunc %.9g",
             FCCMESH_SOURCE_DIR, rec, ply, voxel, 4 * voxel);
    FILE *p = popen(cmd, "r");
    if (!p)
        return;
    char line[4096] = "";
    if (!fgets(line, sizeof line, p))
        line[0] = 0;
    int rc = pclose(p);
    const char *k = strstr(line, "\"integrate_ms_per_frame\":");
    if (rc || !k) {
        fprintf(stderr, "accuracy: the Open3D peer failed (%s)\n", cmd);
        unlink(ply);
        return;
    }
    pr->integrate_ms = strtod(k + strlen("\"integrate_ms_per_frame\":"), NULL);
    wmesh m;
    if (read_ply(ply, &m) == 0 && measure(sc, &m, s, truth, nt, o->samples, &pr->acc) == 0) {
        world_topology(&m, &pr->components, &pr->boundary);
        pr->ok = 1;
    }
    wmesh_free(&m);
    unlink(ply);
}

static int run_case(const char *scene, double noise_mm, double s, const char *path, const char *methods,
                    const opts *o)
{
    char uri[512], err[256];
    int n = strcmp(path, "sphere") ? o->frames : o->views;
    scan_uri(uri, sizeof uri, scene, path, n, o->width, o->height, noise_mm);
    source *src = source_open(uri, err, sizeof err);
    if (!src || source_start(src)) {
        fprintf(stderr, "accuracy: %s: %s\n", uri, src ? src->err : err);
        source_close(src);
        return -1;
    }
    sim_scene sc;
    sim_scene_params sp = {0, 0};
    if (sim_scene_make(&sc, scene, &sp, err, sizeof err)) {
        fprintf(stderr, "accuracy: %s\n", err);
        source_close(src);
        return -1;
    }
    bench_frame *fr = bench_hold_frames(src, n, "accuracy");
    grid_t *g = fr ? scan_grid(src, s) : NULL;
    if (!g) {
        fprintf(stderr, "accuracy: no frames or no working volume for %s\n", uri);
        bench_free_frames(fr, n);
        source_close(src);
        return -1;
    }
    integrate_opts io;
    integrate_default_opts(&io, s);
    io.no_return_free = src->no_return_free;
    integrator *it = integrator_new(&io);
    double t0 = bench_now_s();
    for (int i = 0; i < n; i++)
        if (integrate_frame(it, g, &fr[i].f, NULL, NULL, err, sizeof err)) {
            fprintf(stderr, "accuracy: %s\n", err);
            return -1;
        }
    double ims = (bench_now_s() - t0) * 1000 / n;
    size_t ntruth = 0;
    double *truth = surface_samples(&sc, o->samples / 4, 0.5 * s, 11, &ntruth);

    peer_result peer[2];
    memset(peer, 0, sizeof peer);
    if (o->peer) {
        char dir[] = "/tmp/fccmesh-accuracy-XXXXXX", rec[300];
        if (mkdtemp(dir)) {
            snprintf(rec, sizeof rec, "%s/frames.fccrec", dir);
            record_hints h = {0};
            h.has_volume = 1;
            memcpy(h.volume, src->volume, sizeof h.volume);
            record_writer *w = record_writer_open_hints(rec, 1, &h, err, sizeof err);
            int ok = w != NULL;
            for (int i = 0; ok && i < n; i++)
                ok = record_writer_write(w, &fr[i].f, err, sizeof err) == 0;
            ok = w && record_writer_close(w, err, sizeof err) == 0 && ok;
            if (ok) {
                run_peer(rec, s, &sc, s, truth, ntruth, o, &peer[0]);
                run_peer(rec, 1.26 * s, &sc, s, truth, ntruth, o, &peer[1]);
            }
            unlink(rec);
            rmdir(dir);
        }
    }
    source_close(src);

    char list[256];
    snprintf(list, sizeof list, "%s", methods);
    for (char *save = NULL, *m = strtok_r(list, ",", &save); m; m = strtok_r(NULL, ",", &save)) {
        const extractor *ex = extractor_find(m);
        if (!ex || ex->lattice != LATTICE_FCC) {
            fprintf(stderr, "accuracy: unknown fcc method '%s'\n", m);
            continue;
        }
        mesh mm;
        double m0 = bench_now_s();
        if (march_full(g, ex, &mm, NULL))
            return -1;
        double mms = (bench_now_s() - m0) * 1000;
        mesh_topology tp;
        mesh_topology_compute(&mm, &tp);
        wmesh wm;
        accuracy acc;
        to_world(g, &mm, &wm);
        measure(&sc, &wm, s, truth, ntruth, o->samples, &acc);
        printf("{\"bench\":\"accuracy\",\"scene\":\"%s\",\"noise_mm\":%g,\"spacing\":%g,\"path\":\"%s\",\"frames\":%d,"
               "\"width\":%d,\"height\":%d,\"method\":\"%s\",\"triangles\":%u,\"err_mean\":%.4f,\"err_rms\":%.4f,"
               "\"err_p95\":%.4f,\"err_max\":%.4f,\"err_bias\":%.4f,\"completeness\":%.4f,\"components\":%u,\"euler\":%lld,"
               "\"closed\":%s,\"manifold\":%s,\"integrate_ms_per_frame\":%.2f,\"march_ms\":%.1f",
               scene, noise_mm, s, path, n, o->width, o->height, m, tp.triangles, acc.mean, acc.rms, acc.p95, acc.max,
               acc.bias, acc.completeness, tp.components, (long long)tp.euler, tp.boundary_edges ? "false" : "true",
               tp.manifold ? "true" : "false", ims, mms);
        for (int k = 0; k < 2; k++) {
            if (!peer[k].ok)
                continue;
            const char *sfx = k ? "_equal_density" : "";
            printf(",\"peer%s_voxel\":%g,\"peer%s_err_mean\":%.4f,\"peer%s_err_p95\":%.4f,\"peer%s_completeness\":%.4f,"
                   "\"peer%s_components\":%u,\"peer%s_boundary_edges\":%llu,\"peer%s_integrate_ms_per_frame\":%.2f,"
                   "\"vs_open3d%s_err_mean\":%.3f",
                   sfx, (k ? 1.26 : 1) * s, sfx, peer[k].acc.mean, sfx, peer[k].acc.p95, sfx, peer[k].acc.completeness,
                   sfx, peer[k].components, sfx, (unsigned long long)peer[k].boundary, sfx, peer[k].integrate_ms, sfx,
                   acc.mean / peer[k].acc.mean);
        }
        printf("}\n");
        fflush(stdout);
        wmesh_free(&wm);
        mesh_free(&mm);
    }
    free(truth);
    integrator_free(it);
    grid_free(g);
    bench_free_frames(fr, n);
    return 0;
}

struct grid *bench_scan_grid(const char *scene, double spacing, const char *path, int frames, int width, int height,
                             double noise_mm)
{
    char uri[512], err[256];
    scan_uri(uri, sizeof uri, scene, path, frames, width, height, noise_mm);
    source *src = source_open(uri, err, sizeof err);
    if (!src || source_start(src)) {
        fprintf(stderr, "%s: %s\n", uri, src ? src->err : err);
        source_close(src);
        return NULL;
    }
    grid_t *g = scan_grid(src, spacing);
    integrate_opts io;
    integrate_default_opts(&io, spacing);
    io.no_return_free = src->no_return_free;
    integrator *it = integrator_new(&io);
    int ok = g != NULL;
    for (int i = 0; ok && i < frames; i++) {
        frame f;
        ok = source_next(src, &f, -1) == 1 && !integrate_frame(it, g, &f, NULL, NULL, err, sizeof err);
    }
    integrator_free(it);
    source_close(src);
    if (!ok) {
        fprintf(stderr, "%s: cannot fuse the frames\n", uri);
        grid_free(g);
        return NULL;
    }
    return g;
}

int bench_accuracy(int argc, char **argv)
{
    const char *scenes = "ball,torus,genus2,room", *noises = "0,5", *spacings = "0.01,0.02", *paths = "orbit,sphere";
    const char *methods = "delaunay,tetra,rd", *peer = "auto";
    opts o = {640, 480, 120, 60, 0, 200000};
    for (int i = 1; i < argc; i++) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!v) {
            fprintf(stderr, "accuracy: %s needs a value\n", a);
            return 2;
        }
        i++;
        if (!strcmp(a, "--scenes"))
            scenes = v;
        else if (!strcmp(a, "--noise"))
            noises = v;
        else if (!strcmp(a, "--spacings"))
            spacings = v;
        else if (!strcmp(a, "--paths"))
            paths = v;
        else if (!strcmp(a, "--methods"))
            methods = v;
        else if (!strcmp(a, "--width"))
            o.width = atoi(v);
        else if (!strcmp(a, "--height"))
            o.height = atoi(v);
        else if (!strcmp(a, "--frames"))
            o.frames = atoi(v);
        else if (!strcmp(a, "--views"))
            o.views = atoi(v);
        else if (!strcmp(a, "--samples"))
            o.samples = (size_t)atol(v);
        else if (!strcmp(a, "--peer"))
            peer = v;
        else {
            fprintf(stderr, "accuracy: unknown option %s\n", a);
            return 2;
        }
    }
    if (o.width < 8 || o.height < 8 || o.frames < 1 || o.views < 1 || o.samples < 100) {
        fprintf(stderr, "accuracy: bad sizes\n");
        return 2;
    }
    o.peer = !strcmp(peer, "on") ? 1 : !strcmp(peer, "off") ? 0 : have_open3d();
    if (!strcmp(peer, "on") && !have_open3d())
        fprintf(stderr, "accuracy: --peer on, but /usr/bin/python3 cannot import open3d\n");
    char sl[256], nl[64], spl[64], pl[64];
    snprintf(sl, sizeof sl, "%s", scenes);
    int rc = 0;
    for (char *s1 = NULL, *sc = strtok_r(sl, ",", &s1); sc; sc = strtok_r(NULL, ",", &s1)) {
        snprintf(nl, sizeof nl, "%s", noises);
        for (char *s2 = NULL, *no = strtok_r(nl, ",", &s2); no; no = strtok_r(NULL, ",", &s2)) {
            snprintf(spl, sizeof spl, "%s", spacings);
            for (char *s3 = NULL, *sp = strtok_r(spl, ",", &s3); sp; sp = strtok_r(NULL, ",", &s3)) {
                snprintf(pl, sizeof pl, "%s", paths);
                for (char *s4 = NULL, *pa = strtok_r(pl, ",", &s4); pa; pa = strtok_r(NULL, ",", &s4))
                    rc |= run_case(sc, atof(no), atof(sp), pa, methods, &o) != 0;
            }
        }
    }
    return rc ? 1 : 0;
}
