/* Capture threads: one per source. Each loops on source_next (100 ms timeout, so it notices
 * a stop promptly), optionally appends the frame to the --record file (first source only),
 * copies it into the frame queue (which drops its oldest frame when full, or for a source paced
 * by no clock waits for room, and, with several sources, hands frames to the worker in
 * timestamp order) and counts it. A source that ends
 * (EOF) or fails stops its thread, tells the queue (it holds no other source's frames any
 * longer) and logs its counters; the daemon keeps serving its mesh. */
#include <stdio.h>
#include <string.h>
#include "daemon/daemon.h"
#include "base/clock.h"
#include "drivers/record.h"

static record_writer *g_rec;   /* --record of source 0; written by its thread only */

static void *capture_main(void *p)
{
    capture_ctx *cx = p;
    fccmeshd *d = cx->d;
    char err[256];
    const char *end = "stopped";
    uint64_t drops = 0; /* queued frames (of any source) this one's pushes dropped */
    while (!atomic_load(&d->stopping)) {
        frame f;
        int r = source_next(cx->src, &f, 100);
        const source_counters *sc = &cx->src->c;
        atomic_store(&cx->frames, sc->frames);
        atomic_store(&cx->no_pose, sc->no_pose_range + sc->no_pose_gap + sc->no_pose_late);
        atomic_store(&cx->pose_lag_us, sc->pose_lag_us);
        atomic_store(&cx->pose_lag_us_max, sc->pose_lag_us_max);
        if (r == 0)
            continue;
        if (r == SOURCE_EOF) {
            end = "ended";
            break;
        }
        if (r < 0) {
            dlog(LOG_ERROR, "source %s: %s", d->cfg.source[cx->index], cx->src->err);
            end = "failed";
            break;
        }
        uint64_t now = fcc_now_ns();
        if (cx->index == 0 && g_rec && record_writer_write(g_rec, &f, err, sizeof err)) {
            dlog(LOG_ERROR, "--record: %s (recording stopped)", err);
            record_writer_close(g_rec, err, sizeof err);
            g_rec = NULL;
        }
        atomic_fetch_add(&d->c.frames_in, 1);
        /* a source paced by no clock waits for the worker; a live one drops the oldest frame */
        int q = cx->src->unpaced ? frame_queue_push_wait(d->frames, &f, cx->index, now, &d->stopping)
                                 : frame_queue_push(d->frames, &f, cx->index, now);
        if (q < 0 && !atomic_load(&d->stopping))
            dlog(LOG_WARN, "out of memory queueing a frame (dropped)");
        if (q == 1 && !drops++) /* the first drop is logged; the end line counts them all */
            dlog(LOG_WARN, "source %s: the worker falls behind, the frame queue drops its oldest frames "
                           "(--queue-frames; STATS frames_dropped)", cx->src->name);
    }
    frame_queue_source_done(d->frames, cx->index);   /* it no longer holds the other sources' frames */
    char line[300];
    source_counters_line(cx->src, line, sizeof line);
    dlog(drops ? LOG_WARN : LOG_INFO, "source %s %s (%s): %s; %llu dropped by the full frame queue", cx->src->name,
         end, d->cfg.source[cx->index], line, (unsigned long long)drops);
    atomic_fetch_sub(&d->c.sources_running, 1);
    return NULL;
}

int capture_start(fccmeshd *d)
{
    char err[256];
    if (d->cfg.record[0]) {
        g_rec = record_writer_open_hints(d->cfg.record, 0, &d->hints, err, sizeof err);
        if (!g_rec) {
            dlog(LOG_ERROR, "--record: %s", err);
            return -1;
        }
    }
    for (int i = 0; i < d->n_cap; i++) {
        capture_ctx *cx = &d->cap[i];
        if (source_start(cx->src) < 0) {
            dlog(LOG_ERROR, "source %s: cannot start: %s", d->cfg.source[i], cx->src->err);
            return -1;
        }
        atomic_fetch_add(&d->c.sources_running, 1);
        if (pthread_create(&cx->thread, NULL, capture_main, cx)) {
            atomic_fetch_sub(&d->c.sources_running, 1);
            dlog(LOG_ERROR, "cannot start a capture thread");
            return -1;
        }
        cx->started = 1;
    }
    return 0;
}

void capture_stop(fccmeshd *d)
{
    char err[256];
    for (int i = 0; i < d->n_cap; i++)
        if (d->cap[i].src)
            source_pose_close(d->cap[i].src);   /* frames waiting for poses give up */
    for (int i = 0; i < d->n_cap; i++) {
        capture_ctx *cx = &d->cap[i];
        if (cx->started)
            pthread_join(cx->thread, NULL);
        cx->started = 0;
        if (cx->src)
            source_close(cx->src);
        cx->src = NULL;
    }
    if (g_rec && record_writer_close(g_rec, err, sizeof err))
        dlog(LOG_ERROR, "--record: %s", err);
    g_rec = NULL;
}
