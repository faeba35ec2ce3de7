/* The thread pool (grid/task_pool.h) against a single-threaded oracle that does not use it:
 *   - every index in [0, n) is handed to fn exactly once (a per-index call count), on 1..8
 *     threads, n from 0 to a few thousand, the pool reused for many runs;
 *   - fn always gets the caller's arg and a worker in [0, threads);
 *   - the results written by index equal a plain loop's, and per-worker partial sums add up
 *     to the loop's total (a pool that skips, repeats or mixes up items fails here, not by a
 *     crash);
 *   - the run returns only when every call is done (the counts are read right after it);
 *   - NULL and a pool of one run the loop in the caller (worker 0, the caller's thread). */
#include <stdarg.h>
#include <stddef.h>
#include <setjmp.h>
#include <stdint.h>
#include <cmocka.h>
#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <string.h>
#include "grid/task_pool.h"

#define MAX_WORKERS 8

/* the work: a 64-bit mix of the index (any function the loop and the pool both evaluate) */
static uint64_t item_value(size_t i, uint64_t salt)
{
    uint64_t x = (uint64_t)i * UINT64_C(0x9E3779B97F4A7C15) + salt;
    x ^= x >> 31;
    x *= UINT64_C(0xBF58476D1CE4E5B9);
    x ^= x >> 29;
    return x;
}

typedef struct run {
    uint64_t salt;
    size_t n;
    atomic_int *calls;        /* per index */
    uint64_t *out;            /* per index */
    uint64_t part[MAX_WORKERS]; /* per worker: sum of its items (each worker writes only its own) */
    atomic_int bad_worker;
    int threads;
    pthread_t caller;
    atomic_int on_caller;     /* calls made on the caller's thread */
} run;

static void fn(void *arg, size_t i, int worker)
{
    run *r = arg;
    if (worker < 0 || worker >= r->threads || i >= r->n) {
        atomic_fetch_add(&r->bad_worker, 1);
        return;
    }
    atomic_fetch_add(&r->calls[i], 1);
    uint64_t v = item_value(i, r->salt);
    r->out[i] = v;
    r->part[worker] += v;
    if (pthread_equal(pthread_self(), r->caller))
        atomic_fetch_add(&r->on_caller, 1);
}

/* One run of n items on pool p (threads as it reports), checked against the plain loop. */
static void check_run(task_pool *p, size_t n, uint64_t salt)
{
    run r;
    memset(&r, 0, sizeof r);
    r.salt = salt;
    r.n = n;
    r.threads = task_pool_threads(p);
    assert_true(r.threads >= 1 && r.threads <= MAX_WORKERS);
    r.calls = calloc(n + 1, sizeof *r.calls);
    r.out = calloc(n + 1, sizeof *r.out);
    assert_non_null(r.calls);
    assert_non_null(r.out);
    r.caller = pthread_self();
    atomic_init(&r.bad_worker, 0);
    atomic_init(&r.on_caller, 0);
    task_pool_run(p, n, fn, &r);
    /* the oracle: the same items in a plain loop, no pool */
    uint64_t total = 0, parts = 0;
    for (size_t i = 0; i < n; i++) {
        uint64_t want = item_value(i, salt);
        total += want;
        if (atomic_load(&r.calls[i]) != 1)
            fail_msg("threads %d, n %zu: item %zu called %d times", r.threads, n, i, atomic_load(&r.calls[i]));
        if (r.out[i] != want)
            fail_msg("threads %d, n %zu: item %zu wrong result", r.threads, n, i);
    }
    assert_int_equal(atomic_load(&r.calls[n]), 0); /* nothing past the end */
    assert_int_equal(atomic_load(&r.bad_worker), 0);
    for (int w = 0; w < MAX_WORKERS; w++) {
        if (w >= r.threads)
            assert_true(r.part[w] == 0);
        parts += r.part[w];
    }
    assert_true(parts == total);
    if (r.threads == 1) /* one thread: the caller ran everything */
        assert_int_equal(atomic_load(&r.on_caller), (int)n);
    free(r.calls);
    free(r.out);
}

static const size_t SIZES[] = {0, 1, 2, 3, 5, 7, 8, 9, 16, 63, 64, 65, 100, 257, 1000, 1023, 4096, 4099};

static void test_every_item_once(void **st)
{
    (void)st;
    for (int t = 1; t <= MAX_WORKERS; t++) {
        task_pool *p = task_pool_new(t);
        assert_non_null(p);
        assert_int_equal(task_pool_threads(p), t);
        /* the same pool for every size, twice over: runs must not leak into each other */
        for (int rep = 0; rep < 2; rep++)
            for (size_t k = 0; k < sizeof SIZES / sizeof SIZES[0]; k++)
                check_run(p, SIZES[k], (uint64_t)(t * 1000 + rep * 100) + k);
        task_pool_free(p);
    }
}

/* Many short runs in a row on one pool: a run that returned before its last call, or a call
 * of an earlier run arriving late, shows as a count other than 1. */
static void test_back_to_back_runs(void **st)
{
    (void)st;
    task_pool *p = task_pool_new(4);
    assert_non_null(p);
    for (int k = 0; k < 300; k++)
        check_run(p, (size_t)(k % 13), (uint64_t)k);
    task_pool_free(p);
}

static void test_null_pool_runs_in_caller(void **st)
{
    (void)st;
    assert_int_equal(task_pool_threads(NULL), 1);
    for (size_t k = 0; k < sizeof SIZES / sizeof SIZES[0]; k++)
        check_run(NULL, SIZES[k], k);
    task_pool *p = task_pool_new(0); /* <= 1: no extra thread */
    assert_non_null(p);
    assert_int_equal(task_pool_threads(p), 1);
    check_run(p, 500, 77);
    task_pool_free(p);
    assert_true(task_pool_cores() >= 1);
}

int main(void)
{
    const struct CMUnitTest tests[] = {
        cmocka_unit_test(test_every_item_once),
        cmocka_unit_test(test_back_to_back_runs),
        cmocka_unit_test(test_null_pool_runs_in_caller),
    };
    return cmocka_run_group_tests(tests, NULL, NULL);
}
