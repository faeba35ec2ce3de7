/* Bounded drop-oldest frame queue (see frame_queue.h): a ring of pointers under a mutex. */
#include "daemon/frame_queue.h"
#include "base/clock.h"
#include <errno.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

struct frame_queue {
    pthread_mutex_t mu;
    pthread_cond_t cv;
    queued_frame **ring;
    int cap, head, len;
    int closed;
    uint64_t dropped, pushed;
};

frame_queue *frame_queue_new(int capacity)
{
    if (capacity < 1)
        capacity = 1;
    frame_queue *q = calloc(1, sizeof *q);
    if (!q)
        return NULL;
    q->ring = calloc((size_t)capacity, sizeof *q->ring);
    if (!q->ring) {
        free(q);
        return NULL;
    }
    q->cap = capacity;
    pthread_mutex_init(&q->mu, NULL);
    pthread_condattr_t ca;
    pthread_condattr_init(&ca);
    pthread_condattr_setclock(&ca, CLOCK_MONOTONIC);
    pthread_cond_init(&q->cv, &ca);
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
        queued_frame_free(q->ring[(q->head + i) % q->cap]);
    free(q->ring);
    pthread_mutex_destroy(&q->mu);
    pthread_cond_destroy(&q->cv);
    free(q);
}

int frame_queue_push(frame_queue *q, const frame *f, int source, uint64_t t_in_ns)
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
    if (q->closed) {
        pthread_mutex_unlock(&q->mu);
        queued_frame_free(qf);
        return -1;
    }
    if (q->len == q->cap) {
        old = q->ring[q->head];
        q->head = (q->head + 1) % q->cap;
        q->len--;
        q->dropped++;
        dropped = 1;
    }
    q->ring[(q->head + q->len) % q->cap] = qf;
    q->len++;
    q->pushed++;
    pthread_cond_signal(&q->cv);
    pthread_mutex_unlock(&q->mu);
    queued_frame_free(old);
    return dropped;
}

int frame_queue_pop(frame_queue *q, queued_frame **out, int timeout_ms)
{
    struct timespec dl = {0, 0};
    if (timeout_ms >= 0)
        dl = fcc_timespec(fcc_now_ns() + (uint64_t)timeout_ms * 1000000u);
    pthread_mutex_lock(&q->mu);
    while (q->len == 0 && !q->closed) {
        if (timeout_ms < 0)
            pthread_cond_wait(&q->cv, &q->mu);
        else if (pthread_cond_timedwait(&q->cv, &q->mu, &dl) == ETIMEDOUT)
            break;
    }
    int rc;
    if (q->len > 0) {
        *out = q->ring[q->head];
        q->head = (q->head + 1) % q->cap;
        q->len--;
        rc = 1;
    } else {
        rc = q->closed ? -1 : 0;
    }
    pthread_mutex_unlock(&q->mu);
    return rc;
}

void frame_queue_close(frame_queue *q)
{
    pthread_mutex_lock(&q->mu);
    q->closed = 1;
    pthread_cond_broadcast(&q->cv);
    pthread_mutex_unlock(&q->mu);
}

uint64_t frame_queue_dropped(frame_queue *q)
{
    pthread_mutex_lock(&q->mu);
    uint64_t d = q->dropped;
    pthread_mutex_unlock(&q->mu);
    return d;
}

uint64_t frame_queue_pushed(frame_queue *q)
{
    pthread_mutex_lock(&q->mu);
    uint64_t d = q->pushed;
    pthread_mutex_unlock(&q->mu);
    return d;
}

int frame_queue_length(frame_queue *q)
{
    pthread_mutex_lock(&q->mu);
    int n = q->len;
    pthread_mutex_unlock(&q->mu);
    return n;
}
