/* The integrate+march worker: pops frames (up to 8 already waiting are integrated together,
 * so a burst costs one march), integrates them into the grid, notes the flipped points in
 * the mesher, re-marches the dirty blocks and posts the delta to the publisher. The delta is
 * stamped with the arrival time of the oldest frame in it (for latency measurement). After
 * a state load the mesher starts with every block dirty: the first march rebuilds the mesh. */
#include <stdio.h>
#include "daemon/daemon.h"
#include "daemon/publisher.h"

#define WORKER_BATCH 8

static void march_and_post(fccmeshd *d, uint64_t t_in)
{
    mesh_delta delta = {0};
    size_t dirty = mesher_dirty_count(d->mesher);
    uint64_t t0 = mono_ns();
    if (march_dirty(d->mesher, &delta) < 0) /* the finished part is still published */
        dlog(LOG_ERROR, "out of memory re-marching %zu blocks; %zu left dirty for the next pass", dirty,
             mesher_dirty_count(d->mesher));
    uint64_t us = (mono_ns() - t0) / 1000;
    atomic_store(&d->c.march_us_last, us);
    atomic_fetch_add(&d->c.march_us_total, us);
    atomic_fetch_add(&d->c.dirty_blocks, dirty);
    atomic_store(&d->c.worker_seq, mesher_seq(d->mesher));
    if (delta.n == 0) {
        mesh_delta_free(&delta);
        return;
    }
    atomic_fetch_add(&d->c.deltas, 1);
    publisher_post(d->pub, &delta, t_in);
}

static void *worker_main(void *p)
{
    fccmeshd *d = p;
    flip_list flips = {0};
    char err[256];
    if (mesher_dirty_count(d->mesher))
        march_and_post(d, mono_ns());
    for (;;) {
        queued_frame *qf;
        int r = frame_queue_pop(d->frames, &qf, 200);
        if (r < 0 || atomic_load(&d->stopping)) {
            if (r > 0)
                queued_frame_free(qf);
            break;
        }
        if (r == 0)
            continue;
        uint64_t t_in = qf->t_in_ns, t0 = mono_ns(), batch = 0;
        for (int k = 0; qf; k++) {
            batch++;
            integrate_stats ist = {0};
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
        atomic_fetch_add(&d->c.integrate_us_total, (mono_ns() - t0) / 1000);
        if (mesher_dirty_count(d->mesher))
            march_and_post(d, t_in);
        atomic_fetch_add(&d->c.frames_settled, batch);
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
