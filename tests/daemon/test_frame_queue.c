/* The capture -> worker frame queue: drop-oldest when full (waiting for room instead for a
 * source paced by no clock), FIFO for one source, and the
 * timestamp-order window for several (frames pushed out of order come out in timestamp
 * order; a stalled or ended source holds the others at most the bound; memory stays bounded). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <pthread.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>
#include "base/clock.h"
#include "daemon/frame_queue.h"

#define MS 1000000ull

static void push(frame_queue *q, int src, uint64_t ts)
{
    frame f;
    memset(&f, 0, sizeof f);
    f.timestamp_ns = ts;
    f.sequence = ts;
    assert_true(frame_queue_push(q, &f, src, fcc_now_ns()) >= 0);
}

/* pop with a timeout; returns the timestamp, or ~0 on timeout */
static uint64_t pop_ts(frame_queue *q, int timeout_ms, int *src)
{
    queued_frame *qf;
    int r = frame_queue_pop(q, &qf, timeout_ms);
    if (r != 1)
        return ~0ull;
    uint64_t ts = qf->f.timestamp_ns;
    if (src)
        *src = qf->source;
    queued_frame_free(qf);
    return ts;
}

static void sleep_ms(int ms)
{
    struct timespec ts = {ms / 1000, (long)(ms % 1000) * 1000000L};
    nanosleep(&ts, NULL);
}

static void test_fifo_one_source(void **st)
{
    (void)st;
    frame_queue *q = frame_queue_new(3);
    frame_queue_order(q, 1, 50 * MS);   /* one source: no window */
    push(q, 0, 30);
    push(q, 0, 10);   /* a backwards timestamp stays in arrival order */
    push(q, 0, 20);
    push(q, 0, 40);   /* full: drops the oldest (30) */
    assert_int_equal(frame_queue_dropped(q), 1);
    assert_int_equal(pop_ts(q, 0, NULL), 10);
    assert_int_equal(pop_ts(q, 0, NULL), 20);
    assert_int_equal(pop_ts(q, 0, NULL), 40);
    assert_int_equal(pop_ts(q, 0, NULL), ~0ull);
    frame_queue_free(q);
}

static void test_interleave_by_timestamp(void **st)
{
    (void)st;
    frame_queue *q = frame_queue_new(16);
    frame_queue_order(q, 2, 5000 * MS);   /* long: nothing here waits for the bound */
    /* source 1 is delayed: source 0's frames 10, 20, 30 arrive before source 1's 5, 15, 25 */
    push(q, 0, 10 * MS);
    push(q, 0, 20 * MS);
    push(q, 0, 30 * MS);
    assert_int_equal(pop_ts(q, 0, NULL), ~0ull);   /* held: source 1 has not reached 10 ms */
    push(q, 1, 5 * MS);
    push(q, 1, 15 * MS);
    push(q, 1, 25 * MS);
    static const uint64_t want[] = {5, 10, 15, 20, 25};
    for (int i = 0; i < 5; i++) {
        int src = -1;
        assert_int_equal(pop_ts(q, 0, &src), want[i] * MS);
        assert_int_equal(src, (int)(want[i] % 10 == 5));
    }
    /* 30 waits for source 1 to pass it */
    assert_int_equal(pop_ts(q, 0, NULL), ~0ull);
    push(q, 1, 35 * MS);
    assert_int_equal(pop_ts(q, 0, NULL), 30 * MS);
    frame_queue_stats s;
    frame_queue_get_stats(q, &s);
    assert_int_equal(s.out_of_order, 0);
    assert_true(s.reordered >= 3);
    assert_int_equal(s.by_bound, 0);
    /* the ended source holds nobody: 35 of source 1 waits for source 0, until source 0 ends */
    assert_int_equal(pop_ts(q, 0, NULL), ~0ull);
    frame_queue_source_done(q, 0);
    assert_int_equal(pop_ts(q, 0, NULL), 35 * MS);
    frame_queue_free(q);
}

typedef struct late_pusher {
    frame_queue *q;
    int delay_ms;
} late_pusher;

static void *push_later(void *p)
{
    late_pusher *lp = p;
    sleep_ms(lp->delay_ms);
    push(lp->q, 1, 5 * MS);
    push(lp->q, 1, 50 * MS);
    return NULL;
}

/* A blocked pop wakes when the other source catches up, and gets the earlier frame first. The
 * bound (10 min) is far longer than the pops' own timeouts (60 s): a frame released by the
 * bound instead of the push would come after the pops gave up, so no clock is read here. */
static void test_pop_wakes_on_other_source(void **st)
{
    (void)st;
    frame_queue *q = frame_queue_new(8);
    frame_queue_order(q, 2, 600000 * MS);
    push(q, 0, 10 * MS);
    late_pusher lp = {q, 30};
    pthread_t th;
    assert_int_equal(pthread_create(&th, NULL, push_later, &lp), 0);
    uint64_t a = pop_ts(q, 60000, NULL);
    uint64_t b = pop_ts(q, 60000, NULL);
    pthread_join(th, NULL);
    assert_int_equal(a, 5 * MS);
    assert_int_equal(b, 10 * MS);
    frame_queue_stats s;
    frame_queue_get_stats(q, &s);
    assert_int_equal(s.by_bound, 0);   /* woken by the push, not by the bound */
    frame_queue_free(q);
}

/* A source that stalls holds the other one no longer than the bound. */
static void test_stalled_source_bounded(void **st)
{
    (void)st;
    frame_queue *q = frame_queue_new(8);
    frame_queue_order(q, 2, 50 * MS);
    /* source 0 never starts: source 1's frame waits the bound, then goes */
    push(q, 1, 1 * MS);
    assert_int_equal(pop_ts(q, 0, NULL), ~0ull);
    assert_int_equal(pop_ts(q, 60000, NULL), 1 * MS);
    frame_queue_free(q);

    q = frame_queue_new(8);
    frame_queue_order(q, 2, 200 * MS);
    push(q, 1, 1 * MS);
    push(q, 0, 1 * MS);
    assert_int_equal(pop_ts(q, 0, NULL), 1 * MS);
    assert_int_equal(pop_ts(q, 0, NULL), 1 * MS);
    /* source 1 stalls from here; source 0 goes on. Held at least the bound (a lower bound on
     * a wait holds on any machine); that the bound released it is counted (by_bound), not
     * timed */
    uint64_t t0 = fcc_now_ns();
    push(q, 0, 2 * MS);
    assert_int_equal(pop_ts(q, 0, NULL), ~0ull);      /* held at first */
    assert_int_equal(pop_ts(q, 60000, NULL), 2 * MS); /* released by the bound */
    uint64_t held = fcc_now_ns() - t0;
    assert_true(held >= 180 * MS);
    frame_queue_stats s;
    frame_queue_get_stats(q, &s);
    assert_int_equal(s.by_bound, 1);
    /* still stalled: later frames of source 0 go straight through (a pop that does not wait
     * gets them; counted as released by the bound, as the one before) */
    sleep_ms(250);
    push(q, 0, 3 * MS);
    assert_int_equal(pop_ts(q, 0, NULL), 3 * MS);
    frame_queue_get_stats(q, &s);
    assert_int_equal(s.by_bound, 2);
    /* the stalled source comes back with an old frame: integrated late, counted */
    push(q, 1, 1500000ull);
    push(q, 0, 4 * MS);
    assert_int_equal(pop_ts(q, 0, NULL), 1500000ull);
    frame_queue_get_stats(q, &s);
    assert_int_equal(s.out_of_order, 1);
    frame_queue_free(q);
}

/* Memory stays bounded: a held window never grows past the capacity (full releases). */
static void test_full_releases_and_bounds(void **st)
{
    (void)st;
    frame_queue *q = frame_queue_new(4);
    frame_queue_order(q, 2, 60000 * MS);
    push(q, 1, 0);
    for (int i = 1; i <= 3; i++)
        push(q, 0, (uint64_t)i * MS);   /* source 1 is far behind: all held */
    assert_int_equal(frame_queue_length(q), 4);
    assert_int_equal(pop_ts(q, 0, NULL), 0);    /* released: source 0 passed it */
    push(q, 0, 4 * MS);                          /* full again, source 1 still behind */
    assert_int_equal(pop_ts(q, 0, NULL), 1 * MS); /* the full queue releases without waiting */
    for (int i = 5; i <= 20; i++)
        push(q, 0, (uint64_t)i * MS);
    assert_true(frame_queue_length(q) <= 4);
    assert_int_equal(frame_queue_dropped(q), 15);
    frame_queue_close(q);
    int n = 0;
    while (pop_ts(q, 0, NULL) != ~0ull)
        n++;
    assert_int_equal(n, 4);   /* a closed queue drains without holding */
    frame_queue_free(q);
}

/* frame_queue_push_wait (a source paced by no clock): into a full queue it waits until the
 * worker takes a frame, drops none, and keeps the order; closing (or the stop flag) ends a
 * wait with -1, nothing queued. */
typedef struct waiter { frame_queue *q; atomic_int *stop; uint64_t ts; int rc; } waiter;

static void *push_waiting(void *p)
{
    waiter *w = p;
    frame f;
    memset(&f, 0, sizeof f);
    f.timestamp_ns = f.sequence = w->ts;
    w->rc = frame_queue_push_wait(w->q, &f, 0, fcc_now_ns(), w->stop);
    return NULL;
}

static void test_push_wait_lossless(void **st)
{
    (void)st;
    frame_queue *q = frame_queue_new(2);
    atomic_int stop = 0;
    push(q, 0, 1);
    push(q, 0, 2);
    waiter w = {q, &stop, 3, -2};
    pthread_t th;
    assert_int_equal(pthread_create(&th, NULL, push_waiting, &w), 0);
    struct timespec ms50 = {0, 50000000};
    nanosleep(&ms50, NULL);
    assert_int_equal(frame_queue_length(q), 2); /* still waiting: nothing dropped for it */
    assert_int_equal(pop_ts(q, 100, NULL), 1);
    pthread_join(th, NULL);
    assert_int_equal(w.rc, 0);
    assert_int_equal(pop_ts(q, 100, NULL), 2);
    assert_int_equal(pop_ts(q, 100, NULL), 3);
    frame_queue_stats qs;
    frame_queue_get_stats(q, &qs);
    assert_int_equal(qs.dropped, 0);
    assert_int_equal(qs.pushed, 3);
    /* full again: the stop flag, then closing, end a wait */
    push(q, 0, 4);
    push(q, 0, 5);
    w.ts = 6;
    assert_int_equal(pthread_create(&th, NULL, push_waiting, &w), 0);
    nanosleep(&ms50, NULL);
    atomic_store(&stop, 1);
    pthread_join(th, NULL);
    assert_int_equal(w.rc, -1);
    atomic_store(&stop, 0);
    assert_int_equal(pthread_create(&th, NULL, push_waiting, &w), 0);
    nanosleep(&ms50, NULL);
    frame_queue_close(q);
    pthread_join(th, NULL);
    assert_int_equal(w.rc, -1);
    frame_queue_get_stats(q, &qs);
    assert_int_equal(qs.dropped, 0);
    assert_int_equal(qs.pushed, 5);
    frame_queue_free(q);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_fifo_one_source),         cmocka_unit_test(test_interleave_by_timestamp),
        cmocka_unit_test(test_pop_wakes_on_other_source), cmocka_unit_test(test_stalled_source_bounded),
        cmocka_unit_test(test_full_releases_and_bounds), cmocka_unit_test(test_push_wait_lossless),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
