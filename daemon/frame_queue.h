/* A bounded, thread-safe queue of owned frame copies between capture threads and the worker.
 * Pushing into a full queue drops the OLDEST queued frame and counts it, so a slow worker
 * sees the freshest frames. pop blocks until a frame arrives, the timeout passes or the queue
 * is closed. Frames popped are the caller's: free them with queued_frame_free.
 */
#ifndef FCCMESH_DAEMON_FRAME_QUEUE_H
#define FCCMESH_DAEMON_FRAME_QUEUE_H
#include <stdint.h>
#include "base/frame.h"

typedef struct queued_frame {
    frame f;            /* f.data points into buf */
    uint8_t *buf;
    int source;         /* index of the source that captured it */
    uint64_t t_in_ns;   /* CLOCK_MONOTONIC when it entered the daemon */
} queued_frame;

typedef struct frame_queue frame_queue;

frame_queue *frame_queue_new(int capacity);
void frame_queue_free(frame_queue *q);        /* frees queued frames */
/* Copy f into the queue. 0 queued, 1 queued after dropping the oldest, -1 on OOM/closed. */
int frame_queue_push(frame_queue *q, const frame *f, int source, uint64_t t_in_ns);
/* 1 with *out, 0 on timeout, -1 when closed and empty. timeout_ms < 0: wait forever. */
int frame_queue_pop(frame_queue *q, queued_frame **out, int timeout_ms);
void frame_queue_close(frame_queue *q);       /* wakes every waiter */
uint64_t frame_queue_dropped(frame_queue *q);
uint64_t frame_queue_pushed(frame_queue *q);
int frame_queue_length(frame_queue *q);
void queued_frame_free(queued_frame *qf);

#endif
