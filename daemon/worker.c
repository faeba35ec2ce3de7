/* The integrate+march worker: pops frames (up to 8 already waiting are integrated together,
 * so a burst costs one march), integrates them into the grid, notes the flipped points in
 * the mesher, re-marches the dirty blocks, encodes their records in the codings sessions use
 * (in parallel on the pool) and posts the delta to the publisher. The delta is
 * stamped with the arrival time of the oldest frame in it (for latency measurement). Blocks
 * whose re-march only moved vertices a little are held back (--hold-steps); once no frame
 * has come for WORKER_FLUSH_MS they are re-marched and posted exactly (the flush delta is
 * stamped with the flush's own start), and only then are their frames counted as settled. After
 * a state load the mesher starts with every block dirty: the first march rebuilds the mesh.
 *
 * Checkpoints (--state with --checkpoint-interval): between batches, once an interval has
 * passed and the mesh sequence moved, the worker copies the grid (grid_clone: a memcpy per
 * block, the only part that costs the worker anything) and hands the copy to the checkpoint
 * thread, which encodes and writes it atomically (grid_file_save) and frees it. While a copy
 * is being written no new one is made, so at most one copy exists. */
#include <stdio.h>
#include "daemon/daemon.h"
#include "base/clock.h"
#include "daemon/publisher.h"
#include "grid/task_pool.h"

#define WORKER_BATCH 8

/* The worker has had no frame this long: the held blocks are re-marched and sent exactly. */
#define WORKER_FLUSH_MS 100

/* The records of a delta's updates in the codings sessions use, encoded on the worker's
 * pool (each block once per coding, as the feed's record cache would on the network thread,
 * which then only adopts them): the network thread, which also runs the sessions' sends,
 * no longer encodes on the critical path, and both cores share the work. */
typedef struct pre_job {
    const mesh_delta *d;
    proto_buf *buf[PROTO_CODING_COUNT];
    int codings[PROTO_CODING_COUNT], nc;
} pre_job;

static void pre_one(void *arg, size_t k, int worker)
{
    (void)worker;
    pre_job *j = arg;
    size_t i = k % j->d->n;
    int c = j->codings[k / j->d->n];
    const block_update *u = &j->d->u[i];
    proto_buf *b = &j->buf[c][i];
    if (!u->m.nt)
        return; /* a removal: the feed drops the block's records, it adopts none */
    /* diff: against the mesh it replaces, which every session a live delta goes to holds */
    int r = c == PROTO_CODING_DIFF ? proto_block_encode_diff(b, u->id, u->revision, &u->m, u->base_revision, &u->base)
                                   : proto_block_encode(b, u->id, u->revision, &u->m, (proto_coding)c);
    if (r < 0)
        b->n = 0; /* encoded again, and the error reported, where a session asks for it */
}

static void pre_encode(fccmeshd *d, const mesh_delta *delta, proto_buf *pre[PROTO_CODING_COUNT])
{
    pre_job j = {.d = delta};
    for (int c = 0; c < PROTO_CODING_COUNT; c++) {
        pre[c] = NULL;
        if (atomic_load(&d->coding_users[c]) > 0 && (pre[c] = calloc(delta->n, sizeof *pre[c])))
            j.codings[j.nc++] = c;
        j.buf[c] = pre[c];
    }
    if (j.nc)
        task_pool_run(d->pool, (size_t)j.nc * delta->n, pre_one, &j);
}

static void march_and_post(fccmeshd *d, uint64_t t_in, int flush)
{
    mesh_delta delta = {0};
    size_t dirty = mesher_dirty_count(d->mesher) + (flush ? mesher_held_count(d->mesher) : 0);
    uint64_t t0 = fcc_now_ns();
    int rc = flush ? mesher_flush(d->mesher, &delta) : mesher_march(d->mesher, &delta);
    if (rc < 0) /* the finished part is still published */
        dlog(LOG_ERROR, "out of memory re-marching %zu blocks; %zu left dirty for the next pass", dirty,
             mesher_dirty_count(d->mesher));
    uint64_t us = (fcc_now_ns() - t0) / 1000;
    atomic_store(&d->c.march_us_last, us);
    atomic_fetch_add(&d->c.march_us_total, us);
    atomic_fetch_add(&d->c.dirty_blocks, dirty);
    atomic_store(&d->c.worker_seq, mesher_seq(d->mesher));
    atomic_store(&d->c.blocks_held, mesher_held_count(d->mesher));
    atomic_store(&d->c.blocks_unheld, mesher_get_stats(d->mesher)->blocks_unheld);
    if (delta.n == 0) {
        mesh_delta_free(&delta);
        return;
    }
    atomic_fetch_add(&d->c.deltas, 1);
    proto_buf *pre[PROTO_CODING_COUNT];
    pre_encode(d, &delta, pre);
    publisher_post(d->pub, &delta, t_in, pre);
}

void checkpoint_maybe(fccmeshd *d)
{
    double iv = d->cfg.checkpoint_interval;
    if (!d->ckpt_started || iv <= 0)
        return;
    uint64_t now = fcc_now_ns();
    if ((double)(now - d->ckpt_last_ns) < iv * 1e9)
        return;
    uint64_t seq = mesher_seq(d->mesher), frames = atomic_load(&d->c.frames_done);
    if (frames == d->ckpt_last_frames || mesher_dirty_count(d->mesher))
        return;   /* the grid did not change since the last checkpoint, or a march is due first */
    pthread_mutex_lock(&d->ckpt_mu);
    int busy = d->ckpt_busy;
    pthread_mutex_unlock(&d->ckpt_mu);
    if (busy)
        return;
    uint64_t t0 = fcc_now_ns();
    grid_t *copy = grid_clone(d->grid);
    atomic_store(&d->checkpoint_copy_us_last, (fcc_now_ns() - t0) / 1000);
    d->ckpt_last_ns = now;
    if (!copy) {
        atomic_fetch_add(&d->checkpoint_failures, 1);
        dlog(LOG_WARN, "checkpoint skipped: out of memory copying the grid");
        return;
    }
    d->ckpt_last_frames = frames;
    pthread_mutex_lock(&d->ckpt_mu);
    d->ckpt_grid = copy;
    d->ckpt_seq = seq;
    d->ckpt_frames = frames;
    d->ckpt_busy = 1;
    pthread_cond_signal(&d->ckpt_cv);
    pthread_mutex_unlock(&d->ckpt_mu);
}

static void *checkpoint_main(void *p)
{
    fccmeshd *d = p;
    char err[512];
    int failing = 0;
    pthread_mutex_lock(&d->ckpt_mu);
    for (;;) {
        while (!d->ckpt_grid && !d->ckpt_quit)
            pthread_cond_wait(&d->ckpt_cv, &d->ckpt_mu);
        if (d->ckpt_quit)
            break;
        grid_t *g = d->ckpt_grid;
        uint64_t seq = d->ckpt_seq, frames = d->ckpt_frames;
        d->ckpt_grid = NULL;
        pthread_mutex_unlock(&d->ckpt_mu);
        uint64_t t0 = fcc_now_ns();
        int rc = state_save_grid(d->cfg.state, g, d->ex->name, d->epoch, seq, d->cfg.n_source ? d->cfg.source[0] : "",
                                 err, sizeof err);
        atomic_store(&d->checkpoint_write_us_last, (fcc_now_ns() - t0) / 1000);
        grid_free(g);
        if (rc) {
            atomic_fetch_add(&d->checkpoint_failures, 1);
            if (!failing++ || failing % 60 == 0)   /* the first failure, then every 60th */
                dlog(LOG_WARN, "checkpoint failed (%d in a row): %s", failing, err);
        } else {
            atomic_store(&d->checkpoint_frames, frames);
            atomic_fetch_add(&d->checkpoints, 1);
            if (failing)
                dlog(LOG_INFO, "checkpoint written to %s again", d->cfg.state);
            failing = 0;
            dlog(LOG_DEBUG, "checkpoint: seq %llu to %s", (unsigned long long)seq, d->cfg.state);
        }
        pthread_mutex_lock(&d->ckpt_mu);
        d->ckpt_busy = 0;
    }
    pthread_mutex_unlock(&d->ckpt_mu);
    return NULL;
}

int checkpoint_start(fccmeshd *d)
{
    if (!d->cfg.state[0] || d->cfg.checkpoint_interval <= 0)
        return 0;
    pthread_mutex_init(&d->ckpt_mu, NULL);
    pthread_cond_init(&d->ckpt_cv, NULL);
    d->ckpt_last_ns = fcc_now_ns();
    d->ckpt_last_frames = 0;
    if (pthread_create(&d->ckpt_thread, NULL, checkpoint_main, d)) {
        pthread_cond_destroy(&d->ckpt_cv);
        pthread_mutex_destroy(&d->ckpt_mu);
        return -1;
    }
    d->ckpt_started = 1;
    return 0;
}

void checkpoint_stop(fccmeshd *d)
{
    if (!d->ckpt_started)
        return;
    pthread_mutex_lock(&d->ckpt_mu);
    d->ckpt_quit = 1;
    pthread_cond_signal(&d->ckpt_cv);
    pthread_mutex_unlock(&d->ckpt_mu);
    pthread_join(d->ckpt_thread, NULL);   /* a write under way finishes first */
    grid_free(d->ckpt_grid);
    d->ckpt_grid = NULL;
    pthread_cond_destroy(&d->ckpt_cv);
    pthread_mutex_destroy(&d->ckpt_mu);
    d->ckpt_started = 0;
}

static void *worker_main(void *p)
{
    fccmeshd *d = p;
    flip_list flips = {0};
    char err[256];
    uint64_t unsettled = 0; /* frames integrated whose changes are not all published (held) */
    if (mesher_dirty_count(d->mesher))
        march_and_post(d, fcc_now_ns(), 0);
    for (;;) {
        queued_frame *qf;
        int r = frame_queue_pop(d->frames, &qf, mesher_held_count(d->mesher) ? WORKER_FLUSH_MS : 200);
        if (r < 0 || atomic_load(&d->stopping)) {
            if (r > 0)
                queued_frame_free(qf);
            break;
        }
        if (r == 0) {
            if (mesher_held_count(d->mesher)) { /* idle: send the held blocks exactly */
                march_and_post(d, fcc_now_ns(), 1);
                atomic_fetch_add(&d->c.flushes, 1);
            }
            if (unsettled && !mesher_held_count(d->mesher)) {
                atomic_fetch_add(&d->c.frames_settled, unsettled);
                unsettled = 0;
            }
            checkpoint_maybe(d);
            continue;
        }
        uint64_t t_in = qf->t_in_ns, t0 = fcc_now_ns(), batch = 0;
        for (int k = 0; qf; k++) {
            batch++;
            integrate_stats ist = {0};
            if (qf->source >= 0 && qf->source < d->n_cap)
                integrator_set_edge_filter(d->integ, d->cap[qf->source].edge_filter);
            if (integrate_frame(d->integ, d->grid, &qf->f, &flips, &ist, err, sizeof err)) {
                atomic_fetch_add(&d->c.frames_bad, 1);
                dlog(LOG_WARN, "frame %llu of source %d refused: %s", (unsigned long long)qf->f.sequence, qf->source,
                     err);
            } else {
                atomic_fetch_add(&d->c.frames_done, 1);
            }
            queued_frame_free(qf);
            qf = NULL;
            if (flips.n && mesher_note_flips(d->mesher, &flips) < 0)
                dlog(LOG_ERROR, "out of memory marking dirty blocks");
            flip_list_clear(&flips);
            if (k + 1 < WORKER_BATCH && frame_queue_pop(d->frames, &qf, 0) != 1)
                qf = NULL;
        }
        atomic_fetch_add(&d->c.integrate_us_total, (fcc_now_ns() - t0) / 1000);
        if (mesher_dirty_count(d->mesher))
            march_and_post(d, t_in, 0);
        /* a frame is settled once its changes are all published: with blocks held, at the flush */
        unsettled += batch;
        if (!mesher_held_count(d->mesher)) {
            atomic_fetch_add(&d->c.frames_settled, unsettled);
            unsettled = 0;
        }
        checkpoint_maybe(d);
    }
    flip_list_free(&flips);
    return NULL;
}

int worker_start(fccmeshd *d)
{
    if (pthread_create(&d->worker, NULL, worker_main, d))
        return -1;
    d->worker_started = 1;
    return 0;
}

void worker_join(fccmeshd *d)
{
    if (d->worker_started)
        pthread_join(d->worker, NULL);
    d->worker_started = 0;
}
