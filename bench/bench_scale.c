/* fccmesh-bench scale: what memory and work a walk through a scene costs today (issue 32,
 * "Scale", item 5: the numbers to measure the grid changes against).
 *
 *   fccmesh-bench scale [--scene room|floor] [--spacing S (0.01)] [--frames N (0: one loop)]
 *       [--width W (640)] [--height H (480)] [--threads N (1)] [--speed M_S (1.0)]
 *       [--method delaunay] [--peer auto|on|off]
 *
 * The sim camera walks the scene's path=walk (docs/drivers.md: room's loop, or floor's loop
 * through every room and door) at --speed metres per second at 30 fps (frames per loop =
 * the loop's length x 30 / speed), noise=kinect (the sensor model: misses are no evidence, so
 * no_return_free is 0, and the source's edge filter is on). Each frame is rendered (not
 * timed), integrated into an fcc grid as fccmeshd does it (integrate_default_opts, the
 * source's working volume, edge filter and no_return_free, min weight 2, the grid's default
 * closure) and the dirty blocks re-marched (the daemon's mesher: hold 2 steps, every volume
 * block marked and marched once before the first frame, flushed after the last), then
 * dropped: frames are not held, so the process holds one frame at a time. With --threads N
 * (> 1) integration and marching run on a task pool of N threads (grid/task_pool.h), as the
 * daemon's --threads. One JSON object on stdout:
 *   bench "scale"; scene, spacing (m), frames, width, height, threads, loop_frames, speed_m_s
 *     (at 30 fps), method;
 *   volume_m3: the source's working volume (the scene's box + 10 % + 5 cm per side), which is
 *     what today's grid allocates before the first frame;
 *   blocks: grid_block_count() at the end; blocks_start: right after the working volume was
 *     made (equal today: every block of the volume exists from the start);
 *   summary_blocks: blocks held as a summary instead of per-point state - 0: no summaries
 *     exist yet (issue 32 item 2 adds them);
 *   grid_bytes: grid_bytes() at the end; grid_bytes_start: after the volume was made;
 *   rss_start_bytes: VmRSS before the grid was made; rss_volume_bytes: VmRSS after the volume
 *     and the mesher's first march of it (before any frame); rss_peak_bytes: VmHWM
 *     (/proc/self/status; getrusage's ru_maxrss if unreadable) after the last frame and the
 *     flush, before the measuring below (which copies the mesh, in world coordinates: the
 *     process then peaks at several times rss_peak_bytes - 10 GB after the floor's 1 cm walk,
 *     5.8 GB after the room's 5 mm one -, which bounds what this bench can measure today);
 *   measured_area_m2, fill_area_m2: area of the final mesh's measured and fill triangles
 *     (surface_classify, then mesh_surface_tidy with MESH_SURFACE_MIN_COMPONENT, as
 *     fccmesh-bench accuracy and fccmesh-cat --surface measured), triangles (all of them);
 *   bytes_per_m2: grid_bytes / measured_area_m2;
 *   integrate_ms_p50, integrate_ms_p99, integrate_ms_max, integrate_ms_mean: per-frame wall
 *     time of integrate_frame (nearest rank); march_ms_p50, march_ms_p99: the mesher's
 *     re-march after each frame; initial_march_ms: the march of the whole volume before the
 *     first frame;
 *   blocks_visited_per_frame, blocks_skipped_per_frame, blocks_free_per_frame,
 *     points_per_frame, blocks_marched_per_frame: integrate_stats and mesher_stats means;
 *   frames_dropped: 0 - the bench is not paced (each frame is integrated before the next is
 *     rendered); drops are what a daemon run measures (fccmeshd replaying a recording of
 *     the walk at rate=1, its STATS frames_dropped);
 *   the Open3D peer (bench/accuracy_peer.h, bench/peer/open3d_tsdf.py, Debian python3-open3d,
 *     one thread), on the same frames (written to a temporary recording as they are made):
 *     ScalableTSDFVolume at voxel 1.26 s (equal point density: the fcc lattice has one point
 *     per 2 s^3), sdf_trunc 3 voxels: peer_voxel, peer_integrate_ms_per_frame, peer_area_m2
 *     (its whole mesh: Open3D has no fill), peer_triangles; peer_rss_bytes: the peer process's
 *     VmHWM at the end (Python and Open3D's libraries included, ~0.2 GB of it before any
 *     frame); peer_rss_base_bytes: its VmRSS before the first frame; peer_bytes_per_m2:
 *     (VmHWM after the last integrate() - peer_rss_base_bytes) / peer_area_m2. Open3D does
 *     not report its volume's size, so that RSS growth stands in for it: an estimate (it
 *     includes the allocator's slack and the frame in hand), not grid_bytes' exact count.
 *     Left out when the peer does not run (--peer off, or auto without Open3D) or fails. */
#include <math.h>
#include <stdint.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <unistd.h>
#include <sys/resource.h>
#include "base/clock.h"
#include "bench/accuracy_mesh.h"
#include "bench/accuracy_peer.h"
#include "drivers/record.h"
#include "drivers/source.h"
#include "grid/integrate.h"
#include "grid/task_pool.h"
#include "march/incremental.h"
#include "march/surface_split.h"
#include "mesh/mesh_surface.h"
#include "sim/scene.h"

/* VmRSS / VmHWM of this process in bytes (getrusage's peak if /proc is unreadable). */
static double proc_bytes(const char *key)
{
    FILE *f = fopen("/proc/self/status", "r");
    char line[256];
    size_t kl = strlen(key);
    while (f && fgets(line, sizeof line, f))
        if (!strncmp(line, key, kl) && line[kl] == ':') {
            fclose(f);
            return atof(line + kl + 1) * 1024.0;
        }
    if (f)
        fclose(f);
    struct rusage ru;
    getrusage(RUSAGE_SELF, &ru);
    return (double)ru.ru_maxrss * 1024.0;
}

static int cmp_double(const void *a, const void *b)
{
    double x = *(const double *)a, y = *(const double *)b;
    return x < y ? -1 : x > y;
}

/* The nearest-rank q-quantile of the n sorted values v. */
static double rank(const double *v, int n, double q)
{
    int k = (int)ceil(q * n) - 1;
    return v[k < 0 ? 0 : k >= n ? n - 1 : k];
}

typedef struct scale_opts {
    const char *scene, *method;
    double spacing, speed;
    int frames, width, height, threads, peer;
} scale_opts;

typedef struct scale_run {
    source *src;
    grid_t *g;
    integrator *it;
    mesher *m;
    task_pool *pool;
    record_writer *rec;
    char dir[64], recpath[128];
    double *ims, *mms;
    mesh_delta d;
    integrate_stats ist;
} scale_run;

static void run_free(scale_run *r)
{
    char err[256];
    if (r->rec)
        record_writer_close(r->rec, err, sizeof err);
    if (r->recpath[0])
        unlink(r->recpath);
    if (r->dir[0])
        rmdir(r->dir);
    mesh_delta_free(&r->d);
    mesher_free(r->m);
    integrator_free(r->it);
    task_pool_free(r->pool);
    grid_free(r->g);
    source_close(r->src);
    free(r->ims);
    free(r->mms);
}

/* The measured and fill areas (m^2) and triangle count of the mesher's final mesh. */
static int measure_areas(const scale_run *r, double *meas, double *fill, size_t *tris)
{
    mesh mm;
    if (mesh_store_union(mesher_store(r->m), &mm))
        return -1;
    uint8_t *kind = malloc(mm.nt ? mm.nt : 1);
    mesh_surface_stats st = {0, 0, 0};
    wmesh wm;
    memset(&wm, 0, sizeof wm);
    int rc = -1;
    if (kind && !surface_classify(r->g, &mm, kind) &&
        !mesh_surface_tidy(&mm, kind, MESH_SURFACE_MIN_COMPONENT, &st) && !to_world(r->g, &mm, &wm)) {
        *meas = wmesh_area(&wm, kind, 1);
        *fill = wmesh_area(&wm, kind, 0);
        *tris = mm.nt;
        rc = 0;
    }
    wmesh_free(&wm);
    free(kind);
    mesh_free(&mm);
    return rc;
}

static int scale_case(const scale_opts *o)
{
    sim_scene sc;
    char err[256], uri[512];
    if (sim_scene_make(&sc, o->scene, NULL, err, sizeof err) || !(sc.walk_half > 0)) {
        fprintf(stderr, "scale: scene %s: %s\n", o->scene, sc.walk_half > 0 ? err : "no walk through it");
        return 2;
    }
    const double L = 8 * (sc.walk_half - sc.walk_corner) + 6.283185307179586 * sc.walk_corner;
    int loop = (int)lround(L * 30 / o->speed), n = o->frames > 0 ? o->frames : loop;
    snprintf(uri, sizeof uri, "sim:scene=%s,fps=0,frames=%d,width=%d,height=%d,noise=kinect,seed=5,path=walk,orbit=%d",
             o->scene, n, o->width, o->height, loop);
    scale_run r;
    memset(&r, 0, sizeof r);
    int rc = 1;
    double rss_start = proc_bytes("VmRSS");
    r.src = source_open(uri, err, sizeof err);
    if (!r.src || source_start(r.src) || !r.src->has_volume) {
        fprintf(stderr, "scale: %s: %s\n", uri, r.src ? r.src->err : err);
        goto out;
    }
    lattice_xf xf;
    xf_identity(&xf);
    xf.s = o->spacing;
    r.g = grid_new(LATTICE_FCC, &xf);
    const extractor *ex = extractor_find(o->method);
    if (!r.g || !ex || ex->lattice != LATTICE_FCC) {
        fprintf(stderr, "scale: %s\n", r.g ? "not an fcc method" : "out of memory");
        goto out;
    }
    grid_set_min_weight(r.g, 2);
    int blo[3], bhi[3];
    grid_volume_from_world(r.g, r.src->volume, r.src->volume + 3, blo, bhi);
    if (grid_set_volume(r.g, blo, bhi, NULL)) {
        fprintf(stderr, "scale: cannot make the working volume at spacing %g\n", o->spacing);
        goto out;
    }
    size_t blocks_start = grid_block_count(r.g), gbytes_start = grid_bytes(r.g);
    integrate_opts io;
    integrate_default_opts(&io, o->spacing);
    io.no_return_free = r.src->no_return_free;
    io.edge_filter = r.src->edge_filter;
    r.it = integrator_new(&io);
    r.m = mesher_new(r.g, ex, 1);
    r.pool = task_pool_new(o->threads);
    r.ims = malloc((size_t)n * sizeof *r.ims);
    r.mms = malloc((size_t)n * sizeof *r.mms);
    if (!r.it || !r.m || !r.pool || !r.ims || !r.mms || mesher_mark_all(r.m)) {
        fprintf(stderr, "scale: out of memory\n");
        goto out;
    }
    integrator_set_pool(r.it, r.pool);
    if (mesher_set_pool(r.m, r.pool))
        goto out;
    mesher_set_hold(r.m, 2 * MESHER_PLACE_STEP);
    if (o->peer) { /* the frames, for the peer, as they are made */
        record_hints h = {0};
        h.has_volume = 1;
        memcpy(h.volume, r.src->volume, sizeof h.volume);
        snprintf(r.dir, sizeof r.dir, "/tmp/fccmesh-scale-XXXXXX");
        if (!mkdtemp(r.dir)) {
            r.dir[0] = 0;
            fprintf(stderr, "scale: no temporary directory for the peer\n");
            goto out;
        }
        snprintf(r.recpath, sizeof r.recpath, "%s/frames.fccrec", r.dir);
        if (!(r.rec = record_writer_open_hints(r.recpath, 1, &h, err, sizeof err))) {
            fprintf(stderr, "scale: %s\n", err);
            goto out;
        }
    }
    double t0 = fcc_now_s();
    if (mesher_march(r.m, &r.d))
        goto out;
    double initial_march = (fcc_now_s() - t0) * 1000, rss_volume = proc_bytes("VmRSS");
    flip_list fl = {0};
    int got = 0;
    for (; got < n; got++) {
        frame f;
        if (source_next(r.src, &f, -1) != 1) {
            fprintf(stderr, "scale: the source ended after %d frames\n", got);
            break;
        }
        flip_list_clear(&fl);
        double a = fcc_now_s();
        int bad = integrate_frame(r.it, r.g, &f, &fl, &r.ist, err, sizeof err);
        double b = fcc_now_s();
        bad = bad || mesher_note_flips(r.m, &fl) || mesher_march(r.m, &r.d);
        double c = fcc_now_s();
        if (bad || (r.rec && record_writer_write(r.rec, &f, err, sizeof err))) {
            fprintf(stderr, "scale: frame %d: %s\n", got, bad ? "integration or march failed" : err);
            break;
        }
        r.ims[got] = (b - a) * 1000;
        r.mms[got] = (c - b) * 1000;
    }
    flip_list_free(&fl);
    if (got < n || mesher_flush(r.m, &r.d))
        goto out;
    double rss_peak = proc_bytes("VmHWM");
    double meas = 0, fill = 0;
    size_t tris = 0;
    if (measure_areas(&r, &meas, &fill, &tris)) {
        fprintf(stderr, "scale: out of memory measuring the mesh\n");
        goto out;
    }
    const mesher_stats *ms = mesher_get_stats(r.m);
    double imean = 0;
    for (int i = 0; i < n; i++)
        imean += r.ims[i] / n;
    qsort(r.ims, (size_t)n, sizeof *r.ims, cmp_double);
    qsort(r.mms, (size_t)n, sizeof *r.mms, cmp_double);
    const double *v = r.src->volume;
    printf("{\"bench\":\"scale\",\"scene\":\"%s\",\"spacing\":%g,\"frames\":%d,\"width\":%d,\"height\":%d,"
           "\"threads\":%d,\"loop_frames\":%d,\"speed_m_s\":%.3f,\"method\":\"%s\",\"volume_m3\":%.2f,"
           "\"blocks\":%zu,\"blocks_start\":%zu,\"summary_blocks\":0,\"grid_bytes\":%zu,\"grid_bytes_start\":%zu,"
           "\"rss_start_bytes\":%.0f,\"rss_volume_bytes\":%.0f,\"rss_peak_bytes\":%.0f,"
           "\"measured_area_m2\":%.3f,\"fill_area_m2\":%.3f,\"triangles\":%zu,\"bytes_per_m2\":%.0f,"
           "\"integrate_ms_p50\":%.2f,\"integrate_ms_p99\":%.2f,\"integrate_ms_max\":%.2f,\"integrate_ms_mean\":%.2f,"
           "\"march_ms_p50\":%.2f,\"march_ms_p99\":%.2f,\"initial_march_ms\":%.1f,"
           "\"blocks_visited_per_frame\":%.0f,\"blocks_skipped_per_frame\":%.0f,\"blocks_free_per_frame\":%.0f,"
           "\"points_per_frame\":%.0f,\"blocks_marched_per_frame\":%.1f,\"frames_dropped\":0",
           o->scene, o->spacing, n, o->width, o->height, o->threads, loop, L / loop * 30, ex->name,
           (v[3] - v[0]) * (v[4] - v[1]) * (v[5] - v[2]), grid_block_count(r.g), blocks_start, grid_bytes(r.g),
           gbytes_start, rss_start, rss_volume, rss_peak, meas, fill, tris,
           meas > 0 ? (double)grid_bytes(r.g) / meas : -1.0, rank(r.ims, n, 0.5), rank(r.ims, n, 0.99),
           r.ims[n - 1], imean, rank(r.mms, n, 0.5), rank(r.mms, n, 0.99), initial_march,
           (double)r.ist.blocks / n, (double)r.ist.blocks_skipped / n, (double)r.ist.blocks_free / n,
           (double)r.ist.points / n, (double)ms->blocks_marched / n);
    fflush(stdout);
    if (r.rec) {
        int ok = record_writer_close(r.rec, err, sizeof err) == 0;
        r.rec = NULL;
        /* the peer runs in its own process: free ours first, so the two never add up */
        mesher_free(r.m), r.m = NULL;
        grid_free(r.g), r.g = NULL;
        peer_scale_result p;
        memset(&p, 0, sizeof p);
        if (ok)
            peer_scale_run(r.recpath, 1.26 * o->spacing, 3, &p);
        else
            fprintf(stderr, "scale: cannot write the peer's recording: %s\n", err);
        if (p.ok) {
            double grown = p.hwm_integrated >= 0 && p.rss_base >= 0 ? p.hwm_integrated - p.rss_base : -1;
            printf(",\"peer_voxel\":%.6f,\"peer_integrate_ms_per_frame\":%.2f,\"peer_area_m2\":%.3f,"
                   "\"peer_triangles\":%.0f,\"peer_rss_bytes\":%.0f,\"peer_rss_base_bytes\":%.0f",
                   p.voxel, p.integrate_ms, p.area_m2, p.triangles, p.hwm, p.rss_base);
            if (grown >= 0 && p.area_m2 > 0)
                printf(",\"peer_bytes_per_m2\":%.0f", grown / p.area_m2);
        }
    }
    printf("}\n");
    rc = 0;
out:
    run_free(&r);
    return rc;
}

int bench_scale(int argc, char **argv)
{
    scale_opts o = {"room", "delaunay", 0.01, 1.0, 0, 640, 480, 1, 0};
    const char *peer = "auto";
    for (int i = 1; i < argc; i += 2) {
        const char *a = argv[i], *v = i + 1 < argc ? argv[i + 1] : NULL;
        if (!v) {
            fprintf(stderr, "scale: %s needs a value\n", a);
            return 2;
        }
        if (!strcmp(a, "--scene"))
            o.scene = v;
        else if (!strcmp(a, "--spacing"))
            o.spacing = atof(v);
        else if (!strcmp(a, "--frames"))
            o.frames = atoi(v);
        else if (!strcmp(a, "--width"))
            o.width = atoi(v);
        else if (!strcmp(a, "--height"))
            o.height = atoi(v);
        else if (!strcmp(a, "--threads"))
            o.threads = atoi(v);
        else if (!strcmp(a, "--speed"))
            o.speed = atof(v);
        else if (!strcmp(a, "--method"))
            o.method = v;
        else if (!strcmp(a, "--peer") && (!strcmp(v, "auto") || !strcmp(v, "on") || !strcmp(v, "off")))
            peer = v;
        else {
            fprintf(stderr, "usage: fccmesh-bench scale [--scene room|floor] [--spacing S] [--frames N] [--width W] "
                            "[--height H] [--threads N] [--speed M_S] [--method M] [--peer auto|on|off]\n");
            return 2;
        }
    }
    if (!(o.spacing > 0) || o.frames < 0 || o.width < 8 || o.height < 8 || o.threads < 1 || !(o.speed > 0)) {
        fprintf(stderr, "scale: bad option values\n");
        return 2;
    }
    o.peer = !strcmp(peer, "on") ? 1 : !strcmp(peer, "off") ? 0 : peer_available();
    if (!strcmp(peer, "on") && !peer_available())
        fprintf(stderr, "scale: --peer on, but /usr/bin/python3 cannot import open3d\n");
    return scale_case(&o);
}
