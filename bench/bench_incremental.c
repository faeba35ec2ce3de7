/* fccmesh-bench incremental [--method M] [--grids 128,256,512] [--frames N]
 * A grid of n^3 positions holds a torus; each frame a ball (radius 20 by default) slides along
 * the torus, changing about 1 % of the blocks of the 256^3 grid (the same change on every grid). Per grid and method: full re-march time, mean
 * incremental time per frame, their ratio, and the wire bytes (meshopt block records) of the
 * mean delta and of the whole mesh. us_per_block: the incremental time over the blocks
 * re-marched (note flips, gather, march, weld, canonicalise, compare, store). full_ms is
 * march_full (block by block, one canonical mesh: the reference the tests use);
 * full_welded_ms is the fastest full extraction (march_welded, one welded mesh in no
 * canonical order) and speedup_vs_welded the incremental time against it. */
#include <math.h>
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include "bench/benchlib.h"
#include "base/clock.h"
#include "march/incremental.h"
#include "proto/proto.h"
#include "sim/shape.h"

static void ball(grid_t *g, const double c[3], double r, int8_t v, flip_list *f)
{
    lattice_kind k = grid_lattice(g);
    for (int z = (int)floor(c[2] - r); z <= (int)ceil(c[2] + r); z++)
        for (int y = (int)floor(c[1] - r); y <= (int)ceil(c[1] + r); y++)
            for (int x = (int)floor(c[0] - r); x <= (int)ceil(c[0] + r); x++) {
                double dx = x - c[0], dy = y - c[1], dz = z - c[2];
                if (dx * dx + dy * dy + dz * dz <= r * r && lattice_is_point(k, x, y, z))
                    grid_set(g, x, y, z, v, f);
            }
}

/* Wire size of a delta: block records in the protocol's meshopt coding (what the daemon
 * sends by default), plus one message header per delta. */
static size_t delta_bytes(const mesh_delta *d)
{
    size_t b = PROTO_HEADER_SIZE;
    proto_buf buf = {0};
    for (size_t i = 0; i < d->n; i++) {
        buf.n = 0;
        if (proto_block_encode(&buf, d->u[i].id, d->u[i].revision, &d->u[i].m, PROTO_CODING_MESHOPT) == 0)
            b += buf.n;
    }
    proto_buf_free(&buf);
    return b;
}

static size_t mesh_wire_bytes(const mesh_store *st)
{
    mesh_delta snap = {0};
    mesh_store_snapshot(st, &snap);
    size_t b = delta_bytes(&snap);
    mesh_delta_free(&snap);
    return b;
}

static int run(const extractor *ex, int n, int frames, double rb)
{
    grid_t *g = grid_new(ex->lattice, NULL);
    shape t = {.kind = SHAPE_TORUS, .c = {n / 2.0 + 0.31, n / 2.0 - 0.17, n / 2.0 + 0.23}, .R = 0.3 * n, .r = 0.1 * n};
    int lo[3] = {0, 0, 0}, hi[3] = {n, n, n};
    shape_digitise(g, &t, lo, hi, 0, NULL);
    mesher *m = mesher_new(g, ex, 1);
    mesh_delta d = {0};
    mesher_mark_all(m);
    mesher_march(m, &d);
    mesh full;
    double best_full = 1e30;
    for (int r = 0; r < 2; r++) {
        double t0 = fcc_now_s();
        march_full(g, ex, &full, NULL);
        double dt = fcc_now_s() - t0;
        if (dt < best_full)
            best_full = dt;
        if (r == 0)
            mesh_free(&full);
    }
    /* the fastest whole-grid alternative: one welded march of the whole box (no canonical
     * order), best of 2 */
    double best_welded = 1e30;
    for (int r = 0; r < 2; r++) {
        mesh w;
        double t0 = fcc_now_s();
        march_welded(g, ex, &w, NULL);
        double dt = fcc_now_s() - t0;
        if (dt < best_welded)
            best_welded = dt;
        mesh_free(&w);
    }
    size_t full_bytes = mesh_wire_bytes(mesher_store(m));
    flip_list f = {0};
    /* the ball rides along the torus tube's surface: it changes occupancy every frame */
    double c[3], inc = 0, changed = 0, dbytes = 0, blocks = 0, flips = 0;
    for (int i = 0; i <= frames; i++) {
        double a = 0.05 * i;
        double nc[3] = {t.c[0] + (t.R + t.r) * cos(a), t.c[1] + (t.R + t.r) * sin(a), t.c[2]};
        if (i)
            ball(g, c, rb, -GRID_LOGODDS_ONE, &f);
        memcpy(c, nc, sizeof c);
        ball(g, c, rb, GRID_LOGODDS_ONE, &f);
        uint64_t marched0 = mesher_get_stats(m)->blocks_marched;
        double t0 = fcc_now_s();
        mesher_note_flips(m, &f);
        mesher_march(m, &d);
        double dt = fcc_now_s() - t0;
        if (i) { /* frame 0 places the ball: not timed */
            inc += dt;
            dbytes += (double)delta_bytes(&d);
            blocks += (double)(mesher_get_stats(m)->blocks_marched - marched0);
            changed += (double)d.n;
            flips += (double)f.n;
        }
        flip_list_clear(&f);
    }
    const mesh_store *st = mesher_store(m);
    double inc_ms = 1e3 * inc / frames, full_ms = 1e3 * best_full;
    size_t nblocks = grid_block_count(g);
    printf("{\"bench\":\"incremental\",\"method\":\"%s\",\"grid\":%d,\"frames\":%d,\"full_ms\":%.3f,"
           "\"incremental_ms\":%.4f,\"speedup\":%.1f,\"delta_bytes\":%.0f,\"full_mesh_bytes\":%zu,"
           "\"triangles\":%u,\"grid_blocks\":%zu,\"flips_per_frame\":%.0f,\"blocks_marched_per_frame\":%.1f,"
           "\"blocks_changed_per_frame\":%.1f,\"changed_fraction\":%.4f,\"ball_radius\":%.1f,"
           "\"held_bytes_per_triangle\":%.1f,\"us_per_block\":%.2f,\"full_welded_ms\":%.3f,"
           "\"speedup_vs_welded\":%.1f}\n",
           ex->name, n, frames, full_ms, inc_ms, full_ms / inc_ms, dbytes / frames, full_bytes, full.nt, nblocks,
           flips / frames, blocks / frames, changed / frames,
           changed / frames / ((double)n * n * n / GRID_B_VOL), rb, (double)mesh_store_bytes(st) / (double)(mesh_store_triangles(st) ? mesh_store_triangles(st) : 1),
           blocks > 0 ? 1e3 * inc_ms * frames / blocks : 0.0, 1e3 * best_welded, 1e3 * best_welded / inc_ms);
    fflush(stdout);
    mesh_free(&full);
    mesh_delta_free(&d);
    flip_list_free(&f);
    mesher_free(m);
    grid_free(g);
    return 0;
}

int bench_incremental(int argc, char **argv)
{
    const char *methods = "rd", *grids = "128,256,512";
    int frames = 50;
    double rb = 20;
    for (int i = 1; i < argc; i++) {
        if (!strcmp(argv[i], "--method") && i + 1 < argc)
            methods = argv[++i];
        else if (!strcmp(argv[i], "--grids") && i + 1 < argc)
            grids = argv[++i];
        else if (!strcmp(argv[i], "--frames") && i + 1 < argc)
            frames = atoi(argv[++i]);
        else if (!strcmp(argv[i], "--ball") && i + 1 < argc)
            rb = atof(argv[++i]);
        else {
            fprintf(stderr, "usage: fccmesh-bench incremental [--method M[,M...]|all] [--grids 128,256,512] [--frames N] [--ball R]\n");
            return 2;
        }
    }
    if (frames < 1)
        frames = 1;
    char mbuf[256];
    if (!strcmp(methods, "all")) {
        mbuf[0] = 0;
        for (size_t i = 0; i < extractor_count(); i++) {
            if (i)
                strncat(mbuf, ",", sizeof mbuf - strlen(mbuf) - 1);
            strncat(mbuf, extractor_at(i)->name, sizeof mbuf - strlen(mbuf) - 1);
        }
        methods = mbuf;
    }
    char *ml = strdup(methods);
    for (char *sm, *mn = strtok_r(ml, ",", &sm); mn; mn = strtok_r(NULL, ",", &sm)) {
        const extractor *ex = extractor_find(mn);
        if (!ex) {
            fprintf(stderr, "fccmesh-bench incremental: unknown method '%s'\n", mn);
            free(ml);
            return 2;
        }
        char *gl = strdup(grids);
        for (char *sg, *gn = strtok_r(gl, ",", &sg); gn; gn = strtok_r(NULL, ",", &sg))
            run(ex, atoi(gn), frames, rb);
        free(gl);
    }
    free(ml);
    return 0;
}
