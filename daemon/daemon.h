/* fccmeshd's shared state and the pieces that run it:
 *
 *   capture threads (capture.c): source_next -> copy -> frame_queue (drop oldest when full)
 *   worker thread (worker.c):    frame_queue -> integrate_frame -> mesher_note_flips ->
 *                                mesher_march -> mesh_delta -> publisher inbox + eventfd
 *   network thread (server.c):   epoll loop: listeners, sessions (session.c), signals, the
 *                                STATS timer; publisher.c applies each delta to the feed
 *                                (feed.c: the published mesh_store, its encoded records and
 *                                delta frames) and fans it out; sessions only read the feed.
 *
 * The worker owns the grid and the mesher; the network thread owns the feed (the published
 * store and the record cache) and every session. They meet only in the publisher inbox
 * (mutex) and the counters (atomics). Shutdown: signal -> network thread sends BYE, closes
 * the frame queue, joins the threads; main saves --state from the worker's grid.
 */
#ifndef FCCMESH_DAEMON_DAEMON_H
#define FCCMESH_DAEMON_DAEMON_H
#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <stdint.h>
#include "base/version.h"
#include "daemon/config.h"
#include "daemon/frame_queue.h"
#include "drivers/source.h"
#include "grid/grid.h"
#include "grid/integrate.h"
#include "drivers/record.h"
#include "march/incremental.h"
#include "proto/proto.h"

#define FCCMESHD_VERSION FCCMESH_VERSION

typedef struct publisher publisher;
typedef struct server server;

/* Counters shared between threads (relaxed atomics; STATS reads them). */
typedef struct daemon_counters {
    atomic_uint_fast64_t frames_in;        /* frames captured */
    atomic_uint_fast64_t frames_bad;       /* frames integrate_frame refused */
    atomic_uint_fast64_t frames_done;      /* frames integrated */
    atomic_uint_fast64_t deltas;           /* deltas the worker produced */
    atomic_uint_fast64_t dirty_blocks;     /* blocks re-marched, total */
    atomic_uint_fast64_t march_us_last;    /* last mesher_march, microseconds */
    atomic_uint_fast64_t march_us_total;
    atomic_uint_fast64_t integrate_us_total;
    atomic_uint_fast64_t frames_settled;   /* frames whose delta (if any) was posted */
    atomic_uint_fast64_t worker_seq;       /* mesher seq after the last march */
    atomic_uint_fast64_t blocks_held;      /* blocks held back (small moves) after the last march */
    atomic_uint_fast64_t blocks_unheld;    /* small moves published anyway (a publishing neighbour shares a moved vertex), total */
    atomic_uint_fast64_t flushes;          /* idle flushes of the held blocks */
    atomic_int sources_running;
} daemon_counters;

typedef struct capture_ctx {
    struct fccmeshd *d;
    int index;
    source *src;
    double edge_filter;           /* the source's depth edge filter (set before the worker starts) */
    pthread_t thread;
    int started;
    /* per-source counters for STATS / logs (capture thread writes, anyone reads) */
    atomic_uint_fast64_t frames, no_pose, pose_lag_us, pose_lag_us_max;
    uint64_t poses_rx, poses_backwards;   /* POSE messages taken / dropped (network thread) */
} capture_ctx;

typedef struct fccmeshd {
    daemon_config cfg;
    const extractor *ex;
    grid_t *grid;                 /* worker-owned */
    mesher *mesher;               /* worker-owned */
    integrator *integ;            /* worker-owned */
    struct task_pool *pool;       /* --threads: the worker's helpers */
    record_hints hints;           /* the working volume, no-return rule and edge filter in use (for --record) */
    uint64_t epoch;
    uint64_t start_seq;           /* seq the published stream starts from (restart: 0) */
    frame_queue *frames;
    capture_ctx cap[CONFIG_MAX_SOURCES];
    int n_cap;
    pthread_t worker;
    int worker_started;
    atomic_int stopping;          /* set by the network thread on a signal */
    publisher *pub;
    /* live sessions per coding (network thread writes, worker reads): the worker encodes the
     * records of each delta in parallel for the codings in use (publisher_post's pre) */
    atomic_int coding_users[PROTO_CODING_COUNT];
    server *srv;
    daemon_counters c;
    /* --checkpoint-interval: the worker hands a copy of the grid to the checkpoint thread */
    pthread_t ckpt_thread;
    int ckpt_started;
    pthread_mutex_t ckpt_mu;
    pthread_cond_t ckpt_cv;
    grid_t *ckpt_grid;            /* a copy waiting to be written (NULL: none) */
    uint64_t ckpt_seq;            /* its sequence */
    int ckpt_busy;                /* a copy is waiting or being written */
    int ckpt_quit;
    uint64_t ckpt_last_ns;        /* worker: when the last copy was made */
    uint64_t ckpt_last_frames;    /* worker: frames integrated then (none since: no checkpoint) */
    atomic_uint_fast64_t checkpoints, checkpoint_failures, checkpoint_copy_us_last, checkpoint_write_us_last;
    atomic_uint_fast64_t checkpoint_frames;   /* frames integrated into the last checkpoint written */
    uint64_t ckpt_frames;                     /* ... into the copy waiting (with ckpt_mu) */
} fccmeshd;

/* logging to stderr, filtered by cfg.log_level */
void dlog(log_level lvl, const char *fmt, ...) __attribute__((format(printf, 2, 3)));
void dlog_set_level(log_level lvl);

int capture_start(fccmeshd *d);           /* one thread per opened source */
void capture_stop(fccmeshd *d);           /* join; sources are closed */

int worker_start(fccmeshd *d);
void worker_join(fccmeshd *d);

/* --state: load into a fresh grid (returns it and the metadata's epoch/seq), save atomically. */
grid_t *state_load(const char *path, const char *method, uint64_t *epoch, uint64_t *seq, char *err, size_t errlen);
int state_save(const char *path, const fccmeshd *d, char *err, size_t errlen);
int state_save_grid(const char *path, const grid_t *g, const char *method, uint64_t epoch, uint64_t seq,
                    const char *src_uri, char *err, size_t errlen);
/* At start: the folder exists and a temporary file can be created beside path. 0 or -1 with
 * a message naming the path. */
int state_check(const char *path, char *err, size_t errlen);
/* Remove PATH.tmp-XXXXXX files left by saves that were killed; returns how many. */
int state_remove_stale(const char *path);

/* Checkpoints (worker.c): the thread that writes them; the worker's hook between batches. */
int checkpoint_start(fccmeshd *d);
void checkpoint_stop(fccmeshd *d);        /* a copy still waiting is dropped (the final save follows) */
void checkpoint_maybe(fccmeshd *d);       /* worker thread */

#endif
