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
 *       [--peer auto|on|off] [--dropout P (sim misses: no evidence)] [--closure hull|volume]
 * One JSON line per case and method. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include "bench/accuracy_mesh.h"
#include "bench/benchlib.h"
#include "base/clock.h"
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

/* ---- one case ---------------------------------------------------------------------------- */

/* The sim URI of a scan: n frames on a path (sphere: n views; orbit: n per turn; turntable:
 * its default three rings share the n frames). */
static void scan_uri(char *uri, size_t len, const char *scene, const char *path, int n, int width, int height,
                     double noise_mm, double dropout)
{
    int k = !strcmp(path, "turntable") ? (n / 3 > 0 ? n / 3 : 1) : n;
    int l = snprintf(uri, len, "sim:scene=%s,fps=0,frames=%d,width=%d,height=%d,noise=%g,seed=5,path=%s,%s=%d", scene,
                     n, width, height, noise_mm / 1000, path, strcmp(path, "sphere") ? "orbit" : "views", k);
    if (dropout > 0 && l > 0 && (size_t)l < len) /* misses are then no evidence (no_return_free off) */
        snprintf(uri + l, len - (size_t)l, ",dropout=%g", dropout);
}

/* Total area of a world mesh (square metres). */
static double wmesh_area(const wmesh *m)
{
    double a = 0;
    for (size_t i = 0; i < m->nt; i++) {
        const double *p = m->v + 3 * m->t[i][0], *q = m->v + 3 * m->t[i][1], *r = m->v + 3 * m->t[i][2];
        double e[3] = {q[0] - p[0], q[1] - p[1], q[2] - p[2]}, f[3] = {r[0] - p[0], r[1] - p[1], r[2] - p[2]};
        double c[3] = {e[1] * f[2] - e[2] * f[1], e[2] * f[0] - e[0] * f[2], e[0] * f[1] - e[1] * f[0]};
        a += 0.5 * sqrt(c[0] * c[0] + c[1] * c[1] + c[2] * c[2]);
    }
    return a;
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
    double dropout;   /* --dropout P: sim pixels with no return (misses then carve nothing) */
    unsigned closure; /* --closure hull|volume (0: the grid's default) */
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
    scan_uri(uri, sizeof uri, scene, path, n, o->width, o->height, noise_mm, o->dropout);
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
    if (o->closure)
        grid_set_closure(g, o->closure, NULL);
    integrate_opts io;
    integrate_default_opts(&io, s);
    io.no_return_free = src->no_return_free;
    io.edge_filter = src->edge_filter;
    integrator *it = integrator_new(&io);
    double t0 = fcc_now_s();
    for (int i = 0; i < n; i++)
        if (integrate_frame(it, g, &fr[i].f, NULL, NULL, err, sizeof err)) {
            fprintf(stderr, "accuracy: %s\n", err);
            return -1;
        }
    double ims = (fcc_now_s() - t0) * 1000 / n;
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
        double m0 = fcc_now_s();
        if (march_full(g, ex, &mm, NULL))
            return -1;
        double mms = (fcc_now_s() - m0) * 1000;
        mesh_topology tp;
        mesh_topology_compute(&mm, &tp);
        wmesh wm;
        accuracy acc;
        to_world(g, &mm, &wm);
        measure(&sc, &wm, s, truth, ntruth, o->samples, &acc);
        printf("{\"bench\":\"accuracy\",\"scene\":\"%s\",\"noise_mm\":%g,\"spacing\":%g,\"path\":\"%s\",\"frames\":%d,"
               "\"width\":%d,\"height\":%d,\"method\":\"%s\",\"triangles\":%u,\"err_mean\":%.4f,\"err_rms\":%.4f,"
               "\"err_p95\":%.4f,\"err_max\":%.4f,\"err_bias\":%.4f,\"completeness\":%.4f,\"components\":%u,\"euler\":%lld,"
               "\"closed\":%s,\"manifold\":%s,\"integrate_ms_per_frame\":%.2f,\"march_ms\":%.1f,\"dropout\":%g,"
               "\"area_m2\":%.4f,\"closure\":\"%s\"",
               scene, noise_mm, s, path, n, o->width, o->height, m, tp.triangles, acc.mean, acc.rms, acc.p95, acc.max,
               acc.bias, acc.completeness, tp.components, (long long)tp.euler, tp.boundary_edges ? "false" : "true",
               tp.manifold ? "true" : "false", ims, mms, o->dropout, wmesh_area(&wm), grid_closure(g) & GRID_CLOSURE_HULL ? "hull" : "volume");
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
    scan_uri(uri, sizeof uri, scene, path, frames, width, height, noise_mm, 0);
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
    io.edge_filter = src->edge_filter;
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
    opts o = {640, 480, 120, 60, 0, 200000, 0, 0};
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
        else if (!strcmp(a, "--dropout"))
            o.dropout = atof(v);
        else if (!strcmp(a, "--closure") && (!strcmp(v, "hull") || !strcmp(v, "volume")))
            o.closure = !strcmp(v, "hull") ? GRID_CLOSURE_HULL | GRID_CLOSURE_VOLUME : GRID_CLOSURE_VOLUME;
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
