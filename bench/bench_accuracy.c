/* fccmesh-bench accuracy: how close the fused depth mesh is to the true surface.
 *
 * Per case (scene x noise x spacing x path) the simulator renders the frames once (not
 * timed); they are integrated into an fcc grid exactly as fccmeshd does it (integrate_frame
 * with integrate_default_opts, the source's no_return_free - 0 for noise=kinect: a miss is no
 * evidence -, min weight 1 (--min-weight), the source's working volume), timed per frame on one thread, and
 * every requested method marches the grid. Each mesh is measured against the scene's exact
 * signed distance (bench/accuracy_mesh.c). Peer (optional, like VTK): Open3D's
 * ScalableTSDFVolume on the same frames (bench/accuracy_peer.c, bench/peer/open3d_tsdf.py,
 * Debian python3-open3d, one thread), sdf_trunc 3 voxels, as issue 30 measured (--peer-trunc; ours is
 * integrate_default_opts' 3 s), measured the same way.
 *
 *   fccmesh-bench accuracy [--scenes ball,torus,genus2,room,tabletop] [--noise 0,5,kinect]
 *       [--spacings 0.01,0.02] [--paths orbit,rings,hemisphere,sphere,turntable]
 *       [--methods delaunay,tetra,rd] [--width 640 --height 480]
 *       [--frames N (orbit, rings, turntable; default 120) --views N (sphere, hemisphere; 60)]
 *       [--samples N] [--peer auto|on|off] [--peer-trunc VOXELS (Open3D's sdf_trunc; 3)]
 *       [--closure hull|volume (the grid's closure, default hull; docs/depth-fusion.md)]
 *       [--min-weight N (observations before a point counts as observed; the daemon's 1)]
 *       [--truncation S (in spacings; the daemon's 3)]
 *
 * Noise: a number is a constant sigma in mm (no dropout, so the sim claims misses as free
 * space); `kinect` is the sim's sensor model (docs/drivers.md: sigma(z), 1 mm steps, flying
 * pixels, 1 % dropout, misses no evidence). Paths (every camera at the scene's suggested distance D from its
 * centre, sim orbit_radius, except the old turntable's):
 *   orbit      one circle at 25 degrees elevation (radius D cos 25, height D sin 25), --frames views;
 *   rings      the sim's turntable with elevations=0:30:60, --frames views shared by the rings;
 *   hemisphere the sim's hemisphere (elevations >= 15 degrees), --views views;
 *   sphere     the sim's golden-spiral sphere, --views views;
 *   turntable  the sim's turntable with its default rings -40:0:40, --frames views.
 *
 * One JSON object per line, per case and method (a bench, not a test: nothing is asserted).
 * Lengths "in spacings" are divided by the grid spacing s; a value that cannot be measured (an
 * empty mesh) is null.
 *   bench "accuracy"; scene, path, method; noise: as given ("0", "5", "kinect"); noise_mm:
 *     sigma in mm, null for kinect; spacing (m); frames; width, height (pixels);
 *   triangles: of the closed mesh (march_full: every triangle, measured and fill);
 *   err_mean, err_rms, err_p95, err_max: |sdf| over --samples area-weighted samples of the
 *     closed mesh, in spacings; err_bias: their signed mean (+ outside);
 *   err_mean_closed: the same as err_mean, under issue 30's name;
 *   completeness: share of the true-surface samples (--samples / 4, about uniform by area;
 *     room: only what faces its inside; not where two solids touch, as a box on the table)
 *     within 2 spacings of the closed mesh;
 *   components, euler, closed (no boundary edge), manifold: the closed mesh's topology
 *     (mesh/mesh_topology.h);
 *   triangles_measured: triangles of the measured surface: the closed mesh's triangles that
 *     surface_classify calls measured, after mesh_surface_tidy with min_component
 *     MESH_SURFACE_MIN_COMPONENT (one fan per vertex, small components to fill), i.e.
 *     fccmesh-cat --surface measured;
 *   fans_split, components_dropped: mesh_surface_tidy's counts (measured triangles of extra
 *     fans, and measured components below min_component, turned to fill);
 *   err_mean_measured, err_p95_measured: |sdf| over area-weighted samples of the measured
 *     surface, in spacings;
 *   completeness_seen: share of the seen true-surface samples within 2 spacings of the
 *     measured surface; seen = visible from at least one frame's pose (bench/accuracy_seen.h:
 *     in the image and the integrator's z range, facing the eye, a clear sphere-traced sight);
 *   completeness_seen_closed: the same against the closed mesh (seen surface that came out as
 *     fill, or not at all);
 *   seen_share: share of the true-surface samples seen;
 *   completeness_seen2, seen2_share: the same for the samples seen by two views or more (our
 *     points are observed at --min-weight, 1 by default; at 2 a surface one view saw is not measured);
 *   components_measured, boundary_edges_measured: the measured surface's topology;
 *   surface_area_m2: the true surface's area (estimated from the sampling band);
 *   unseen_area_m2: surface_area_m2 x (1 - seen_share): true surface no view saw;
 *   fill_area_m2, measured_area_m2: area of the closed mesh's fill triangles (after the tidy:
 *     held-back measured triangles count as fill), and of the measured ones;
 *   integrate_ms_per_frame: our integrate_frame per frame (one thread); march_ms: march_full;
 *   peer at voxel 1.26 s (equal point density: the fcc lattice has one point per 2 s^3), all
 *     measured like ours, in our spacings s, on Open3D's whole mesh (its zero crossings):
 *     peer_voxel (m), peer_sdf_trunc (m), peer_err_mean, peer_err_p95, peer_completeness,
 *     peer_completeness_seen, peer_completeness_seen2, peer_components (by shared vertices),
 *     peer_boundary_edges, peer_integrate_ms_per_frame (Open3D's integrate() calls only, one
 *     thread), vs_open3d_err_mean (err_mean / peer_err_mean), vs_open3d_err_mean_measured
 *     (err_mean_measured / peer_err_mean);
 *   the same at voxel s with the prefix peer_s_ (peer_s_voxel ... peer_s_integrate_ms_per_frame,
 *     vs_open3d_s_err_mean, vs_open3d_s_err_mean_measured);
 *   peer_equal_density_voxel, _err_mean, _err_p95, _completeness, _components,
 *     _boundary_edges, _integrate_ms_per_frame and vs_open3d_equal_density_err_mean: the
 *     voxel 1.26 s set under its earlier names (the same values as peer_*).
 *   Before issue 30 the unprefixed peer_* fields were the voxel s set; they are now the equal
 *   density set issue 30 names, and voxel s moved to peer_s_*.
 * The peer_* fields are left out when the peer does not run or fails. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "bench/accuracy_mesh.h"
#include "bench/accuracy_peer.h"
#include "bench/accuracy_seen.h"
#include "bench/benchlib.h"
#include "base/clock.h"
#include "drivers/source.h"
#include "grid/integrate.h"
#include "march/extractor.h"
#include "march/surface_split.h"
#include "mesh/mesh_surface.h"
#include "mesh/mesh_topology.h"
#include "sim/scene.h"

/* ---- one case ---------------------------------------------------------------------------- */

#define ACC_ORBIT_ELEVATION 25.0 /* degrees: the orbit path's elevation */
#define ACC_RINGS "0:30:60"      /* the rings path's elevations (degrees) */

/* The sim URI of an accuracy scan of scene sc along path (the names of the header comment). */
static int case_uri(char *uri, size_t len, const sim_scene *sc, const char *path, int n, int width, int height,
                    const char *noise)
{
    char nz[32], pth[160];
    if (!strcmp(noise, "kinect"))
        snprintf(nz, sizeof nz, "kinect");
    else
        snprintf(nz, sizeof nz, "%g", atof(noise) / 1000);
    int k = n / 3 > 0 ? n / 3 : 1;
    double e = ACC_ORBIT_ELEVATION * 3.14159265358979323846 / 180, d = sc->orbit_radius;
    if (!strcmp(path, "orbit"))
        snprintf(pth, sizeof pth, "orbit,orbit=%d,orbit_radius=%.9g,orbit_height=%.9g", n, d * cos(e), d * sin(e));
    else if (!strcmp(path, "rings"))
        snprintf(pth, sizeof pth, "turntable,orbit=%d,elevations=%s", k, ACC_RINGS);
    else if (!strcmp(path, "turntable"))
        snprintf(pth, sizeof pth, "turntable,orbit=%d", k);
    else if (!strcmp(path, "sphere") || !strcmp(path, "hemisphere"))
        snprintf(pth, sizeof pth, "%s,views=%d", path, n);
    else
        return -1;
    snprintf(uri, len, "sim:scene=%s,fps=0,frames=%d,width=%d,height=%d,noise=%s,seed=5,path=%s", sc->name, n, width,
             height, nz, pth);
    return 0;
}

static int uses_views(const char *path)
{
    return !strcmp(path, "sphere") || !strcmp(path, "hemisphere");
}

/* The sim URI of bench_scan_grid's scans: n frames on a path (sphere: n views; orbit: n per
 * turn at the scene's suggested height; turntable: its default three rings share the n frames). */
static void scan_uri(char *uri, size_t len, const char *scene, const char *path, int n, int width, int height,
                     double noise_mm)
{
    int k = !strcmp(path, "turntable") ? (n / 3 > 0 ? n / 3 : 1) : n;
    snprintf(uri, len, "sim:scene=%s,fps=0,frames=%d,width=%d,height=%d,noise=%g,seed=5,path=%s,%s=%d", scene, n,
             width, height, noise_mm / 1000, path, strcmp(path, "sphere") ? "orbit" : "views", k);
}

/* An fcc grid of spacing s with the source's working volume and min weight 1 (the daemon's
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
    grid_set_min_weight(g, 1); /* the daemon's default; run_case applies --min-weight */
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
    double peer_trunc; /* Open3D's sdf_trunc in voxels (3: issue 30's set-up) */
    unsigned closure;  /* --closure hull|volume (0: the grid's default, hull) */
    int min_weight;    /* --min-weight N (the daemon's default 1) */
    double truncation; /* --truncation S, in spacings (0: the daemon's default, 3) */
} opts;

/* What a case measures once, for all methods. */
typedef struct truth_set {
    double *pts;         /* true-surface samples */
    uint8_t *seen;
    size_t n, nseen, nseen2; /* seen by one view or more, by two or more */
    double area;         /* m^2 */
} truth_set;

/* ,"key":value with prec decimals, or null when not finite */
static void jnum(const char *key, double v, int prec)
{
    if (isfinite(v))
        printf(",\"%s\":%.*f", key, prec, v);
    else
        printf(",\"%s\":null", key);
}

static void print_peer(const char *pre, const char *vs, const peer_result *p, const accuracy *closed,
                       const accuracy *meas, int legacy)
{
    char k[96];
#define PK(name) (snprintf(k, sizeof k, "%s%s", pre, name), k)
    jnum(PK("_voxel"), p->voxel, 6);
    if (!legacy)
        jnum(PK("_sdf_trunc"), p->sdf_trunc, 6);
    jnum(PK("_err_mean"), p->acc.mean, 4);
    jnum(PK("_err_p95"), p->acc.p95, 4);
    jnum(PK("_completeness"), p->acc.completeness, 4);
    if (!legacy) {
        jnum(PK("_completeness_seen"), p->acc.completeness_seen, 4);
        jnum(PK("_completeness_seen2"), p->acc.completeness_seen2, 4);
    }
    printf(",\"%s\":%u", PK("_components"), p->components);
    printf(",\"%s\":%llu", PK("_boundary_edges"), (unsigned long long)p->boundary);
    jnum(PK("_integrate_ms_per_frame"), p->integrate_ms, 2);
#undef PK
    snprintf(k, sizeof k, "vs_open3d%s_err_mean", vs);
    jnum(k, closed->mean / p->acc.mean, 3);
    if (!legacy) {
        snprintf(k, sizeof k, "vs_open3d%s_err_mean_measured", vs);
        jnum(k, meas->mean / p->acc.mean, 3);
    }
}

/* March g with method ex and print its line. 0, or -1 (out of memory). */
static int run_method(const grid_t *g, const extractor *ex, const sim_scene *sc, double s, const truth_set *tr,
                      const opts *o, const peer_result *peer, const char *head, double ims)
{
    mesh mm, ms;
    memset(&ms, 0, sizeof ms);
    double m0 = fcc_now_s();
    if (march_full(g, ex, &mm, NULL))
        return -1;
    double mms = (fcc_now_s() - m0) * 1000;
    uint8_t *kind = malloc(mm.nt ? mm.nt : 1);
    mesh_surface_stats st = {0, 0, 0};
    wmesh wm, wms;
    memset(&wm, 0, sizeof wm);
    memset(&wms, 0, sizeof wms);
    mesh_topology tp, tpm;
    accuracy acc, am;
    int rc = -1;
    if (!kind || surface_classify(g, &mm, kind) || mesh_surface_tidy(&mm, kind, MESH_SURFACE_MIN_COMPONENT, &st) ||
        mesh_select(&mm, kind, 1, &ms) || mesh_topology_compute(&mm, &tp) || mesh_topology_compute(&ms, &tpm) ||
        to_world(g, &mm, &wm) || to_world(g, &ms, &wms) ||
        measure(sc, &wm, s, tr->pts, tr->n, tr->seen, o->samples, &acc) ||
        measure(sc, &wms, s, tr->pts, tr->n, tr->seen, o->samples, &am))
        goto out;
    double seen_share = tr->n ? (double)tr->nseen / (double)tr->n : 0;
    printf("%s,\"method\":\"%s\",\"triangles\":%u", head, ex->name, tp.triangles);
    jnum("err_mean", acc.mean, 4);
    jnum("err_rms", acc.rms, 4);
    jnum("err_p95", acc.p95, 4);
    jnum("err_max", acc.max, 4);
    jnum("err_bias", acc.bias, 4);
    jnum("completeness", acc.completeness, 4);
    printf(",\"components\":%u,\"euler\":%lld,\"closed\":%s,\"manifold\":%s", tp.components, (long long)tp.euler,
           tp.boundary_edges ? "false" : "true", tp.manifold ? "true" : "false");
    jnum("integrate_ms_per_frame", ims, 2);
    jnum("march_ms", mms, 1);
    printf(",\"triangles_measured\":%u,\"fans_split\":%u,\"components_dropped\":%u", tpm.triangles, st.fans_split,
           st.components_dropped);
    jnum("err_mean_measured", am.mean, 4);
    jnum("err_p95_measured", am.p95, 4);
    jnum("completeness_seen", am.completeness_seen, 4);
    jnum("completeness_seen_closed", acc.completeness_seen, 4);
    jnum("seen_share", seen_share, 4);
    jnum("completeness_seen2", am.completeness_seen2, 4);
    jnum("seen2_share", tr->n ? (double)tr->nseen2 / (double)tr->n : 0, 4);
    printf(",\"components_measured\":%u,\"boundary_edges_measured\":%llu", tpm.components,
           (unsigned long long)tpm.boundary_edges);
    jnum("surface_area_m2", tr->area, 4);
    jnum("unseen_area_m2", tr->area * (1 - seen_share), 4);
    jnum("fill_area_m2", wmesh_area(&wm, kind, 0), 4);
    jnum("measured_area_m2", wmesh_area(&wm, kind, 1), 4);
    jnum("err_mean_closed", acc.mean, 4);
    if (peer[1].ok)
        print_peer("peer", "", &peer[1], &acc, &am, 0);
    if (peer[0].ok)
        print_peer("peer_s", "_s", &peer[0], &acc, &am, 0);
    if (peer[1].ok)
        print_peer("peer_equal_density", "_equal_density", &peer[1], &acc, &am, 1);
    printf("}\n");
    fflush(stdout);
    rc = 0;
out:
    if (rc)
        fprintf(stderr, "accuracy: out of memory measuring %s\n", ex->name);
    wmesh_free(&wm);
    wmesh_free(&wms);
    free(kind);
    mesh_free(&ms);
    mesh_free(&mm);
    return rc;
}

static int run_case(const char *scene, const char *noise, double s, const char *path, const char *methods,
                    const opts *o)
{
    char uri[512], err[256];
    sim_scene sc;
    sim_scene_params sp = {0, 0};
    if (sim_scene_make(&sc, scene, &sp, err, sizeof err)) {
        fprintf(stderr, "accuracy: %s\n", err);
        return -1;
    }
    int n = uses_views(path) ? o->views : o->frames;
    if (case_uri(uri, sizeof uri, &sc, path, n, o->width, o->height, noise)) {
        fprintf(stderr, "accuracy: unknown path '%s' (orbit, rings, hemisphere, sphere, turntable)\n", path);
        return -1;
    }
    source *src = source_open(uri, err, sizeof err);
    if (!src || source_start(src)) {
        fprintf(stderr, "accuracy: %s: %s\n", uri, src ? src->err : err);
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
    grid_set_min_weight(g, (uint8_t)o->min_weight);
    integrate_opts io;
    integrate_default_opts(&io, s);
    if (o->truncation > 0)
        io.truncation = o->truncation * s;
    io.no_return_free = src->no_return_free;
    io.edge_filter = src->edge_filter; /* as the daemon filters each source's frames */
    integrator *it = integrator_new(&io);
    int rc = 0;
    double t0 = fcc_now_s();
    for (int i = 0; !rc && i < n; i++)
        if (integrate_frame(it, g, &fr[i].f, NULL, NULL, err, sizeof err)) {
            fprintf(stderr, "accuracy: %s\n", err);
            rc = -1;
        }
    double ims = (fcc_now_s() - t0) * 1000 / n;
    truth_set tr = {0};
    tr.pts = rc ? NULL : surface_samples(&sc, o->samples / 4, 0.5 * s, 11, &tr.n, &tr.area);
    tr.seen = tr.pts ? malloc(tr.n ? tr.n : 1) : NULL;
    if (!rc && (!tr.seen || samples_seen(&sc, fr, n, io.min_range, io.max_range, tr.pts, tr.n, tr.seen, &tr.nseen))) {
        fprintf(stderr, "accuracy: out of memory\n");
        rc = -1;
    }
    for (size_t i = 0; !rc && i < tr.n; i++)
        tr.nseen2 += tr.seen[i] >= 2;
    peer_result peer[2];
    memset(peer, 0, sizeof peer);
    if (!rc && o->peer) {
        const double vox[2] = {s, 1.26 * s};
        peer_run(fr, n, src->volume, &sc, s, tr.pts, tr.n, tr.seen, o->samples, vox, 2, o->peer_trunc, peer);
    }
    char nmm[32], line[700];
    if (strcmp(noise, "kinect"))
        snprintf(nmm, sizeof nmm, "%g", atof(noise));
    else
        snprintf(nmm, sizeof nmm, "null");
    snprintf(line, sizeof line,
             "{\"bench\":\"accuracy\",\"scene\":\"%s\",\"noise\":\"%s\",\"noise_mm\":%s,\"spacing\":%g,\"path\":\"%s\","
             "\"frames\":%d,\"width\":%d,\"height\":%d,\"closure\":\"%s\",\"edge_filter\":%g",
             scene, noise, nmm, s, path, n, o->width, o->height, o->closure == GRID_CLOSURE_VOLUME ? "volume" : "hull",
             src->edge_filter);
    source_close(src);

    char list[256];
    snprintf(list, sizeof list, "%s", methods);
    for (char *save = NULL, *m = rc ? NULL : strtok_r(list, ",", &save); m; m = strtok_r(NULL, ",", &save)) {
        const extractor *ex = extractor_find(m);
        if (!ex || ex->lattice != LATTICE_FCC) {
            fprintf(stderr, "accuracy: unknown fcc method '%s'\n", m);
            continue;
        }
        if (run_method(g, ex, &sc, s, &tr, o, peer, line, ims))
            rc = -1;
    }
    free(tr.pts);
    free(tr.seen);
    integrator_free(it);
    grid_free(g);
    bench_free_frames(fr, n);
    return rc;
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
    /* the defaults are the ones before issue 30; its matrix: --noise kinect --spacings 0.01,0.005
     * --scenes ball,torus,tabletop --paths orbit,rings,hemisphere,sphere */
    const char *methods = "delaunay,tetra,rd", *peer = "auto";
    opts o = {640, 480, 120, 60, 0, 200000, 3, 0, 1, 0};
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
        else if (!strcmp(a, "--peer-trunc"))
            o.peer_trunc = atof(v);
        else if (!strcmp(a, "--truncation") && atof(v) > 0 && atof(v) < 100)
            o.truncation = atof(v);
        else if (!strcmp(a, "--min-weight") && atoi(v) >= 1 && atoi(v) <= 254)
            o.min_weight = atoi(v);
        else if (!strcmp(a, "--closure") && (!strcmp(v, "hull") || !strcmp(v, "volume")))
            o.closure = !strcmp(v, "hull") ? GRID_CLOSURE_HULL | GRID_CLOSURE_VOLUME : GRID_CLOSURE_VOLUME;
        else {
            fprintf(stderr, "accuracy: unknown option %s\n", a);
            return 2;
        }
    }
    if (o.width < 8 || o.height < 8 || o.frames < 1 || o.views < 1 || o.samples < 100 || !(o.peer_trunc > 0)) {
        fprintf(stderr, "accuracy: bad sizes\n");
        return 2;
    }
    o.peer = !strcmp(peer, "on") ? 1 : !strcmp(peer, "off") ? 0 : peer_available();
    if (!strcmp(peer, "on") && !peer_available())
        fprintf(stderr, "accuracy: --peer on, but /usr/bin/python3 cannot import open3d\n");
    char sl[256], nl[64], spl[64], pl[64];
    snprintf(sl, sizeof sl, "%s", scenes);
    int rc = 0;
    for (char *s1 = NULL, *sc = strtok_r(sl, ",", &s1); sc; sc = strtok_r(NULL, ",", &s1)) {
        snprintf(nl, sizeof nl, "%s", noises);
        for (char *s2 = NULL, *no = strtok_r(nl, ",", &s2); no; no = strtok_r(NULL, ",", &s2)) {
            char *end;
            if (strcmp(no, "kinect") && (strtod(no, &end) < 0 || end == no || *end)) {
                fprintf(stderr, "accuracy: --noise %s: expected mm of sigma or kinect\n", no);
                return 2;
            }
            snprintf(spl, sizeof spl, "%s", spacings);
            for (char *s3 = NULL, *sp = strtok_r(spl, ",", &s3); sp; sp = strtok_r(NULL, ",", &s3)) {
                snprintf(pl, sizeof pl, "%s", paths);
                for (char *s4 = NULL, *pa = strtok_r(pl, ",", &s4); pa; pa = strtok_r(NULL, ",", &s4))
                    rc |= run_case(sc, no, atof(sp), pa, methods, &o) != 0;
            }
        }
    }
    return rc ? 1 : 0;
}
