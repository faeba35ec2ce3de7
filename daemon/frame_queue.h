/* A bounded, thread-safe queue of owned frame copies between capture threads and the worker.
 * Pushing into a full queue drops the OLDEST queued frame (by arrival) and counts it, so a slow
 * worker sees the freshest frames; frame_queue_push_wait instead waits for room (a source
 * that is not paced by a clock: dropping would only lose its frames). pop blocks until a frame is released, the timeout passes or
 * the queue is closed. Frames popped are the caller's: free them with queued_frame_free.
 *
 * Timestamp order (frame_queue_order, several sources): pop hands out the queued frame with
 * the smallest sensor timestamp, and only once it is released: every other running source has
 * delivered a frame at or after its timestamp, or the source holding it is stalled (delivered
 * nothing for hold_ns) or ended (frame_queue_source_done), or the frame has waited hold_ns since
 * it was pushed, or the queue is full, or closed. With one source, or hold_ns 0, the queue is
 * FIFO (arrival order). docs/drivers.md "Several sensors". */
#ifndef FCCMESH_DAEMON_FRAME_QUEUE_H
#define FCCMESH_DAEMON_FRAME_QUEUE_H
#include <stdatomic.h>
#include <stdint.h>
#include "base/frame.h"

typedef struct queued_frame {
    frame f;            /* f.data points into buf */
    uint8_t *buf;
    int source;         /* index of the source that captured it */
    uint64_t t_in_ns;   /* CLOCK_MONOTONIC when it entered the daemon */
} queued_frame;

typedef struct frame_queue frame_queue;

typedef struct frame_queue_stats {
    uint64_t pushed, dropped;
    uint64_t reordered;     /* popped ahead of a frame that was pushed before it */
    uint64_t out_of_order;  /* popped after a frame with a later timestamp (the window was too short) */
    uint64_t by_bound;      /* released by the bound (wait, stall, full) while a source still held it */
} frame_queue_stats;

#define FRAME_QUEUE_MAX_SOURCES 16

frame_queue *frame_queue_new(int capacity);
void frame_queue_free(frame_queue *q);        /* frees queued frames */
/* Interleave n_sources (>= 2 to have an effect) by timestamp, holding a frame at most hold_ns
 * (0: arrival order). Call before the first push. */
void frame_queue_order(frame_queue *q, int n_sources, uint64_t hold_ns);
/* Source `source` delivers no more frames (ended or failed): it holds nobody any longer. */
void frame_queue_source_done(frame_queue *q, int source);
/* Copy f into the queue. 0 queued, 1 queued after dropping the oldest, -1 on OOM/closed. */
int frame_queue_push(frame_queue *q, const frame *f, int source, uint64_t t_in_ns);
/* frame_queue_push that, while the queue is full, waits for the worker to take a frame instead
 * of dropping one: 0 queued, -1 on OOM, or closed or *stop set while waiting (not queued). */
int frame_queue_push_wait(frame_queue *q, const frame *f, int source, uint64_t t_in_ns, const atomic_int *stop);
/* 1 with *out, 0 on timeout, -1 when closed and empty. timeout_ms < 0: wait forever. */
int frame_queue_pop(frame_queue *q, queued_frame **out, int timeout_ms);
void frame_queue_close(frame_queue *q);       /* wakes every waiter */
uint64_t frame_queue_dropped(frame_queue *q);
uint64_t frame_queue_pushed(frame_queue *q);
void frame_queue_get_stats(frame_queue *q, frame_queue_stats *st);
int frame_queue_length(frame_queue *q);
void queued_frame_free(queued_frame *qf);

#endif
