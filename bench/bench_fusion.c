/* fccmesh-bench fusion [--frames N] [--width W] [--height H] [--spacing S] [--method M] [--holds 0,1,2,4]
 * The live pipeline's work per frame, without the daemon's threads or the machine's load in
 * the way: the frames fccmesh-bench e2e replays (the 30 fps camera orbiting the moving scene)
 * integrated one by one into a fresh grid, the dirty blocks re-marched and every updated
 * block encoded as the daemon's record cache does (meshopt), on this thread only. One JSON
 * line per --hold-steps value with the thread's CPU time per frame for integration, march
 * and encoding, the bytes per frame and per final triangle over the whole stream (the flush
 * at the end included), the blocks re-marched, sent, held and re-marched for nothing per
 * frame, the final snapshot's bytes per triangle in the --coding (default meshopt) and its
 * encoding rate, and identical (the mesh after the final flush equals the first value's bit for bit).
 * A client decodes every record into its own store as it comes (--coding diff: records coded
 * against the mesh each update replaces, as the daemon's live deltas are):
 * client_decode_cpu_ms is its CPU time per frame, client_same whether its store ends equal to
 * the mesher's, block for block (revisions included).
 * Frames are rendered first, not timed. */
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include <sys/resource.h>
#include "base/le.h"
#include "bench/benchlib.h"
#include "drivers/source.h"
#include "grid/integrate.h"
#include "march/incremental.h"
#include "proto/proto.h"

static double cpu_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_THREAD_CPUTIME_ID, &ts);
    return (double)ts.tv_sec + (double)ts.tv_nsec * 1e-9;
}

typedef struct fusion_out {
    double integ, march, enc;  /* CPU seconds, total */
    double dec;                /* CPU seconds a client spends decoding the stream into its store */
    mesh_store *client;        /* that client's store */
    int dec_failed;
    double snap_enc;           /* CPU seconds to encode the final snapshot */
    uint64_t bytes, sent, deltas, tris, snap;
    mesh final;
} fusion_out;

static proto_coding coding = PROTO_CODING_MESHOPT; /* --coding */

/* A client's decoding of one record into its store (diff records against what it holds). */
static void client_apply(fusion_out *o, const proto_buf *b)
{
    uint64_t want = 0, have = 0;
    const mesh *base = NULL;
    if (!proto_block_base(b->p, b->n, &want) && want)
        base = mesh_store_find(o->client, le_get64(b->p), &have);
    block_id id;
    uint64_t rev;
    mesh m;
    size_t used;
    if (proto_block_decode_on(b->p, b->n, base, have, &id, &rev, &m, &used) ||
        mesh_store_put(o->client, id, rev, &m) != 1) {
        mesh_free(&m);
        o->dec_failed = 1;
    }
}

/* Every update coded (diff: against the mesh it replaces, as the daemon's live deltas), its
 * bytes counted; then the client decodes the delta's records into its store, timed apart
 * (dec) and taken out of the caller's encoding time. */
static int encode(const mesh_delta *d, proto_buf *b, fusion_out *o)
{
    proto_buf *recs = calloc(d->n ? d->n : 1, sizeof *recs);
    if (!recs)
        return -1;
    (void)b;
    int rc = 0;
    for (size_t k = 0; k < d->n && !rc; k++) {
        const block_update *u = &d->u[k];
        rc = coding == PROTO_CODING_DIFF ? proto_block_encode_diff(&recs[k], u->id, u->revision, &u->m, u->base_revision,
                                                                   &u->base)
                                         : proto_block_encode(&recs[k], u->id, u->revision, &u->m, coding);
        o->bytes += recs[k].n;
    }
    double t1 = cpu_s();
    for (size_t k = 0; k < d->n && !rc; k++)
        client_apply(o, &recs[k]);
    double t2 = cpu_s();
    o->dec += t2 - t1;
    o->enc -= t2 - t1; /* (the caller times the whole call as encoding) */
    for (size_t k = 0; k < d->n; k++)
        proto_buf_free(&recs[k]);
    free(recs);
    o->sent += d->n;
    o->deltas += d->n ? 1 : 0;
    return rc ? -1 : 0;
}

static int run(const extractor *ex, const source *src, double s, bench_frame *fr, int n, int hold, fusion_out *o)
{
    lattice_xf xf;
    xf_identity(&xf);
    xf.s = s;
    grid_t *g = grid_new(LATTICE_FCC, &xf);
    flip_list fl = {0};
    if (!g)
        return -1;
    if (src->has_volume) {
        int blo[3], bhi[3];
        grid_volume_from_world(g, src->volume, src->volume + 3, blo, bhi);
        if (grid_set_volume(g, blo, bhi, &fl))
            return -1;
    }
    grid_set_min_weight(g, 1); /* the daemon's default (--min-weight) */
    integrate_opts io;
    integrate_default_opts(&io, s);
    io.no_return_free = src->no_return_free;
    io.edge_filter = src->edge_filter;
    integrator *it = integrator_new(&io);
    mesher *m = mesher_new(g, ex, 1);
    if (!it || !m)
        return -1;
    mesher_set_hold(m, hold * MESHER_PLACE_STEP);
    mesher_note_flips(m, &fl);
    mesh_delta d = {0};
    proto_buf b = {0};
    memset(o, 0, sizeof *o);
    o->client = mesh_store_new();
    if (!o->client)
        return -1;
    char err[256];
    int rc = 0;
    /* FCCMESH_BENCH_FUSION_DUMP=FILE: per frame "hold frame integrate_ms march_ms encode_ms
     * blocks_marched blocks_sent minor_faults bytes client_decode_ms" (appended; encode_ms
     * without the client's decoding) */
    const char *dump = getenv("FCCMESH_BENCH_FUSION_DUMP");
    FILE *df = dump && *dump ? fopen(dump, "a") : NULL;
    for (int i = 0; i < n && !rc; i++) {
        uint64_t marched0 = mesher_get_stats(m)->blocks_marched, bytes0 = o->bytes;
        double dec0 = o->dec;
        struct rusage ru0, ru1;
        getrusage(RUSAGE_SELF, &ru0);
        flip_list_clear(&fl);
        double t0 = cpu_s();
        if (integrate_frame(it, g, &fr[i].f, &fl, NULL, err, sizeof err)) {
            fprintf(stderr, "fusion: %s\n", err);
            rc = -1;
            break;
        }
        double t1 = cpu_s();
        mesher_note_flips(m, &fl);
        rc = mesher_march(m, &d);
        double t2 = cpu_s();
        rc = rc ? rc : encode(&d, &b, o);
        double t3 = cpu_s();
        o->integ += t1 - t0;
        o->march += t2 - t1;
        o->enc += t3 - t2;
        getrusage(RUSAGE_SELF, &ru1);
        if (df)
            fprintf(df, "%d %d %.3f %.3f %.3f %llu %zu %ld %llu %.3f\n", hold, i, 1e3 * (t1 - t0), 1e3 * (t2 - t1),
                    1e3 * (t3 - t2 - (o->dec - dec0)), (unsigned long long)(mesher_get_stats(m)->blocks_marched - marched0),
                    d.n, ru1.ru_minflt - ru0.ru_minflt, (unsigned long long)(o->bytes - bytes0), 1e3 * (o->dec - dec0));
    }
    if (df)
        fclose(df);
    double t0 = cpu_s(); /* the stream has ended: the daemon's idle flush */
    if (!rc)
        rc = mesher_flush(m, &d);
    double t1 = cpu_s();
    rc = rc ? rc : encode(&d, &b, o);
    o->march += t1 - t0;
    o->enc += cpu_s() - t1;
    o->tris = mesh_store_triangles(mesher_store(m));
    /* the snapshot a fresh client would get: every final block once, record headers included */
    uint64_t snap = 0;
    double ts = cpu_s();
    for (size_t i = 0; !rc && i < mesh_store_ids(mesher_store(m)); i++) {
        block_id id;
        uint64_t rev;
        const mesh *bm = mesh_store_at(mesher_store(m), i, &id, &rev);
        if (!bm || !bm->nt)
            continue;
        b.n = 0;
        rc = proto_block_encode(&b, id, rev, bm, coding);
        snap += b.n;
    }
    o->snap = snap;
    o->snap_enc = cpu_s() - ts;
    if (!rc)
        rc = mesh_store_union(mesher_store(m), &o->final);
    /* the client's store holds the mesher's mesh, block for block */
    int client_same = !o->dec_failed && mesh_store_count(o->client) == mesh_store_count(mesher_store(m));
    for (size_t i = 0; !rc && client_same && i < mesh_store_count(mesher_store(m)); i++) {
        block_id id;
        uint64_t rev, crev = 0;
        const mesh *bm = mesh_store_at(mesher_store(m), i, &id, &rev);
        const mesh *cm = mesh_store_find(o->client, id, &crev);
        client_same = bm && cm && crev == rev && mesh_equal(bm, cm);
    }
    const mesher_stats *st = mesher_get_stats(m);
    printf("{\"bench\":\"fusion\",\"method\":\"%s\",\"frames\":%d,\"hold_steps\":%d,\"integrate_cpu_ms\":%.2f,"
           "\"march_cpu_ms\":%.2f,\"encode_cpu_ms\":%.2f,\"total_cpu_ms\":%.2f,\"client_decode_cpu_ms\":%.2f,\"client_same\":%s,\"bytes_per_frame\":%.0f,"
           "\"stream_bytes_per_triangle\":%.1f,\"coding\":\"%s\",\"snapshot_bytes_per_triangle\":%.3f,\"snapshot_encode_mtri_s\":%.2f,\"triangles\":%llu,\"deltas\":%llu,\"blocks_marched_per_frame\":%.1f,"
           "\"blocks_sent_per_frame\":%.1f,\"blocks_held_per_frame\":%.1f,\"blocks_unheld_per_frame\":%.1f,\"blocks_unchanged_per_frame\":%.1f,\"blocks_resized_per_frame\":%.1f",
           ex->name, n, hold, 1e3 * o->integ / n, 1e3 * o->march / n, 1e3 * o->enc / n,
           1e3 * (o->integ + o->march + o->enc) / n, 1e3 * o->dec / n, client_same ? "true" : "false",
           (double)o->bytes / n,
           o->tris ? (double)o->bytes / (double)o->tris : -1.0, proto_coding_name((int)coding),
           o->tris ? (double)o->snap / (double)o->tris : -1.0,
           o->snap_enc > 0 ? (double)o->tris / o->snap_enc * 1e-6 : -1.0, (unsigned long long)o->tris,
           (unsigned long long)o->deltas, (double)st->blocks_marched / n, (double)o->sent / n,
           (double)st->blocks_held / n, (double)st->blocks_unheld / n,
           (double)(st->blocks_marched - st->blocks_changed - st->blocks_held) / n,
           (double)st->blocks_resized / n);
    proto_buf_free(&b);
    mesh_delta_free(&d);
    mesh_store_free(o->client);
    o->client = NULL;
    flip_list_free(&fl);
    mesher_free(m);
    integrator_free(it);
    grid_free(g);
    return rc;
}

int bench_fusion(int argc, char **argv)
{
    int n = 150, W = 320, H = 240;
    double s = 0.02;
    const char *method = "delaunay";
    char holds[64] = "0,1,2,4";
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
        else if (!strcmp(a, "--coding")) {
            if (proto_coding_parse(v, &coding)) {
                fprintf(stderr, "fusion: unknown coding %s\n", v);
                return 2;
            }
        } else if (!strcmp(a, "--holds"))
            snprintf(holds, sizeof holds, "%s", v);
        else {
            fprintf(stderr, "usage: fccmesh-bench fusion [--frames N] [--width W] [--height H] [--spacing S] "
                            "[--method M] [--holds 0,1,2,4] [--coding none|meshopt|zstd|delta|diff]\n");
            return 2;
        }
    }
    const extractor *ex = extractor_find(method);
    if (n < 1 || W < 1 || H < 1 || s <= 0 || !ex || ex->lattice != LATTICE_FCC) {
        fprintf(stderr, "fusion: bad option values\n");
        return 2;
    }
    char uri[256], err[256];
    snprintf(uri, sizeof uri, "sim:scene=moving,mode=depth,fps=0,frames=%d,width=%d,height=%d", n, W, H);
    source *src = source_open(uri, err, sizeof err);
    if (!src || source_start(src)) {
        fprintf(stderr, "fusion: %s\n", src ? src->err : err);
        source_close(src);
        return 1;
    }
    bench_frame *fr = bench_hold_frames(src, n, "fusion");
    if (!fr) {
        source_close(src);
        return 1;
    }
    int rc = 0, first = 1;
    mesh ref = {0};
    for (char *tok = strtok(holds, ","); tok && !rc; tok = strtok(NULL, ",")) {
        fusion_out o;
        rc = run(ex, src, s, fr, n, atoi(tok), &o);
        printf(",\"identical\":%s}\n", first || mesh_equal(&ref, &o.final) ? "true" : "false");
        fflush(stdout);
        if (first)
            ref = o.final, first = 0;
        else
            mesh_free(&o.final);
    }
    mesh_free(&ref);
    bench_free_frames(fr, n);
    source_close(src);
    return rc;
}
