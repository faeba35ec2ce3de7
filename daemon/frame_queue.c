/* Bounded drop-oldest frame queue with an optional timestamp-ordering window (see
 * frame_queue.h): an array of pointers in arrival order under a mutex. The queue is short
 * (--queue-frames, default 8), so pop scans it for the smallest timestamp. */
#include "daemon/frame_queue.h"
#include "base/clock.h"
#include <errno.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

typedef struct src_state {
    int seen, done;
    uint64_t last_ts;    /* newest sensor timestamp pushed */
    uint64_t last_in;    /* when it last pushed (or when ordering started) */
} src_state;

struct frame_queue {
    pthread_mutex_t mu;
    pthread_cond_t cv;
    pthread_cond_t room; /* a frame was taken, or the queue closed: frame_queue_push_wait */
    queued_frame **q;    /* q[0 .. len-1], oldest arrival first */
    int cap, len;
    int closed;
    int n_src;
    uint64_t hold_ns;
    src_state src[FRAME_QUEUE_MAX_SOURCES];
    int any_out;
    uint64_t max_out_ts;
    frame_queue_stats st;
};

frame_queue *frame_queue_new(int capacity)
{
    if (capacity < 1)
        capacity = 1;
    frame_queue *q = calloc(1, sizeof *q);
    if (!q)
        return NULL;
    q->q = calloc((size_t)capacity, sizeof *q->q);
    if (!q->q) {
        free(q);
        return NULL;
    }
    q->cap = capacity;
    pthread_mutex_init(&q->mu, NULL);
    pthread_condattr_t ca;
    pthread_condattr_init(&ca);
    pthread_condattr_setclock(&ca, CLOCK_MONOTONIC);
    pthread_cond_init(&q->cv, &ca);
    pthread_cond_init(&q->room, &ca);
    pthread_condattr_destroy(&ca);
    return q;
}

void queued_frame_free(queued_frame *qf)
{
    if (!qf)
        return;
    free(qf->buf);
    free(qf);
}

void frame_queue_free(frame_queue *q)
{
    if (!q)
        return;
    for (int i = 0; i < q->len; i++)
        queued_frame_free(q->q[i]);
    free(q->q);
    pthread_mutex_destroy(&q->mu);
    pthread_cond_destroy(&q->cv);
    pthread_cond_destroy(&q->room);
    free(q);
}

void frame_queue_order(frame_queue *q, int n_sources, uint64_t hold_ns)
{
    if (n_sources > FRAME_QUEUE_MAX_SOURCES)
        n_sources = FRAME_QUEUE_MAX_SOURCES;
    uint64_t now = fcc_now_ns();
    pthread_mutex_lock(&q->mu);
    q->n_src = n_sources > 1 && hold_ns ? n_sources : 0;
    q->hold_ns = hold_ns;
    for (int i = 0; i < FRAME_QUEUE_MAX_SOURCES; i++) {
        memset(&q->src[i], 0, sizeof q->src[i]);
        q->src[i].last_in = now;
    }
    pthread_mutex_unlock(&q->mu);
}

void frame_queue_source_done(frame_queue *q, int source)
{
    pthread_mutex_lock(&q->mu);
    if (source >= 0 && source < FRAME_QUEUE_MAX_SOURCES)
        q->src[source].done = 1;
    pthread_cond_broadcast(&q->cv);
    pthread_mutex_unlock(&q->mu);
}

static queued_frame *take(frame_queue *q, int i)
{
    queued_frame *qf = q->q[i];
    memmove(q->q + i, q->q + i + 1, (size_t)(q->len - i - 1) * sizeof *q->q);
    q->len--;
    if (i > 0)
        q->st.reordered++;
    if (q->any_out && qf->f.timestamp_ns < q->max_out_ts)
        q->st.out_of_order++;
    if (!q->any_out || qf->f.timestamp_ns > q->max_out_ts)
        q->max_out_ts = qf->f.timestamp_ns;
    q->any_out = 1;
    pthread_cond_broadcast(&q->room);
    return qf;
}

/* frame_queue_push, and with stop: wait for room while the queue is full (closed or *stop:
 * -1, the frame not queued). */
static int push(frame_queue *q, const frame *f, int source, uint64_t t_in_ns, const atomic_int *stop)
{
    queued_frame *qf = calloc(1, sizeof *qf);
    if (!qf)
        return -1;
    qf->f = *f;
    qf->source = source;
    qf->t_in_ns = t_in_ns;
    if (f->size) {
        qf->buf = malloc(f->size);
        if (!qf->buf) {
            free(qf);
            return -1;
        }
        memcpy(qf->buf, f->data, f->size);
    }
    qf->f.data = qf->buf;
    int dropped = 0;
    queued_frame *old = NULL;
    pthread_mutex_lock(&q->mu);
    while (stop && q->len == q->cap && !q->closed && !atomic_load(stop)) {
        struct timespec dl = fcc_timespec(fcc_now_ns() + 100000000u); /* (stop is polled) */
        pthread_cond_timedwait(&q->room, &q->mu, &dl);
    }
    if (q->closed || (stop && atomic_load(stop))) {
        pthread_mutex_unlock(&q->mu);
        queued_frame_free(qf);
        return -1;
    }
    if (q->len == q->cap) {
        old = q->q[0];
        memmove(q->q, q->q + 1, (size_t)(q->len - 1) * sizeof *q->q);
        q->len--;
        q->st.dropped++;
        dropped = 1;
    }
    q->q[q->len++] = qf;
    q->st.pushed++;
    if (source >= 0 && source < FRAME_QUEUE_MAX_SOURCES) {
        src_state *s = &q->src[source];
        if (!s->seen || f->timestamp_ns > s->last_ts)
            s->last_ts = f->timestamp_ns;
        s->seen = 1;
        s->last_in = t_in_ns;
    }
    pthread_cond_broadcast(&q->cv);
    pthread_mutex_unlock(&q->mu);
    queued_frame_free(old);
    return dropped;
}

int frame_queue_push(frame_queue *q, const frame *f, int source, uint64_t t_in_ns)
{
    return push(q, f, source, t_in_ns, NULL);
}

int frame_queue_push_wait(frame_queue *q, const frame *f, int source, uint64_t t_in_ns, const atomic_int *stop)
{
    return push(q, f, source, t_in_ns, stop);
}

/* The frame to pop next: its index, and *wake = 0 if it is released now, else when it will
 * be (CLOCK_MONOTONIC ns); *bound = 1 if released by the bound rather than by the sources. */
static int next_frame(frame_queue *q, uint64_t now, uint64_t *wake, int *bound)
{
    *wake = 0;
    *bound = 0;
    if (!q->n_src)
        return 0;
    int c = 0;
    for (int i = 1; i < q->len; i++)
        if (q->q[i]->f.timestamp_ns < q->q[c]->f.timestamp_ns)
            c = i;
    const queued_frame *qf = q->q[c];
    uint64_t T = qf->f.timestamp_ns, until = 0;
    int holding = 0;
    for (int j = 0; j < q->n_src; j++) {
        const src_state *s = &q->src[j];
        if (j == qf->source || s->done || (s->seen && s->last_ts >= T))
            continue;
        holding = 1;
        uint64_t stall = s->last_in + q->hold_ns;   /* this source counts as stalled from then */
        if (stall > until)
            until = stall;
    }
    if (!holding)
        return c;
    *bound = 1;
    if (q->closed || q->len == q->cap)
        return c;
    uint64_t waited = qf->t_in_ns + q->hold_ns;
    if (waited < until)
        until = waited;
    if (now < until)
        *wake = until;
    return c;
}

int frame_queue_pop(frame_queue *q, queued_frame **out, int timeout_ms)
{
    uint64_t deadline = timeout_ms >= 0 ? fcc_now_ns() + (uint64_t)timeout_ms * 1000000u : 0;
    int rc = 0;
    pthread_mutex_lock(&q->mu);
    for (;;) {
        uint64_t now = fcc_now_ns(), wake = 0;
        if (q->len > 0) {
            int bound;
            int i = next_frame(q, now, &wake, &bound);
            if (!wake) {
                if (bound)
                    q->st.by_bound++;
                *out = take(q, i);
                rc = 1;
                break;
            }
        } else if (q->closed) {
            rc = -1;
            break;
        }
        if (timeout_ms >= 0 && now >= deadline) {
            rc = 0;
            break;
        }
        uint64_t until = timeout_ms >= 0 ? deadline : 0;
        if (wake && (!until || wake < until))
            until = wake;
        if (!until) {
            pthread_cond_wait(&q->cv, &q->mu);
        } else {
            struct timespec dl = fcc_timespec(until);
            pthread_cond_timedwait(&q->cv, &q->mu, &dl);
        }
    }
    pthread_mutex_unlock(&q->mu);
    return rc;
}

void frame_queue_close(frame_queue *q)
{
    pthread_mutex_lock(&q->mu);
    q->closed = 1;
    pthread_cond_broadcast(&q->cv);
    pthread_cond_broadcast(&q->room);
    pthread_mutex_unlock(&q->mu);
}

void frame_queue_get_stats(frame_queue *q, frame_queue_stats *st)
{
    pthread_mutex_lock(&q->mu);
    *st = q->st;
    pthread_mutex_unlock(&q->mu);
}

uint64_t frame_queue_dropped(frame_queue *q)
{
    frame_queue_stats st;
    frame_queue_get_stats(q, &st);
    return st.dropped;
}

uint64_t frame_queue_pushed(frame_queue *q)
{
    frame_queue_stats st;
    frame_queue_get_stats(q, &st);
    return st.pushed;
}

int frame_queue_length(frame_queue *q)
{
    pthread_mutex_lock(&q->mu);
    int n = q->len;
    pthread_mutex_unlock(&q->mu);
    return n;
}
