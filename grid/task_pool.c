#include "grid/task_pool.h"
#include <pthread.h>
#include <stdatomic.h>
#include <stdlib.h>
#include <unistd.h>

struct task_pool {
    int threads;
    pthread_t *tid;
    pthread_mutex_t mu;
    pthread_cond_t go, done;
    unsigned long gen;   /* bumped per run */
    int quit, busy;      /* busy: extra threads still in the current run */
    size_t n;
    atomic_size_t next;
    void (*fn)(void *, size_t, int);
    void *arg;
};

struct start { task_pool *p; int worker; };

static void work(task_pool *p, int worker)
{
    for (;;) {
        size_t i = atomic_fetch_add(&p->next, 1);
        if (i >= p->n)
            return;
        p->fn(p->arg, i, worker);
    }
}

static void *thread_main(void *a)
{
    struct start *s = a;
    task_pool *p = s->p;
    int worker = s->worker;
    free(s);
    unsigned long seen = 0;
    pthread_mutex_lock(&p->mu);
    for (;;) {
        while (!p->quit && p->gen == seen)
            pthread_cond_wait(&p->go, &p->mu);
        if (p->quit)
            break;
        seen = p->gen;
        pthread_mutex_unlock(&p->mu);
        work(p, worker);
        pthread_mutex_lock(&p->mu);
        if (--p->busy == 0)
            pthread_cond_signal(&p->done);
    }
    pthread_mutex_unlock(&p->mu);
    return NULL;
}

task_pool *task_pool_new(int threads)
{
    task_pool *p = calloc(1, sizeof *p);
    if (!p)
        return NULL;
    p->threads = threads < 1 ? 1 : threads;
    pthread_mutex_init(&p->mu, NULL);
    pthread_cond_init(&p->go, NULL);
    pthread_cond_init(&p->done, NULL);
    atomic_init(&p->next, 0);
    if (p->threads > 1) {
        p->tid = calloc((size_t)p->threads - 1, sizeof *p->tid);
        if (!p->tid) {
            task_pool_free(p);
            return NULL;
        }
        for (int i = 1; i < p->threads; i++) {
            struct start *s = malloc(sizeof *s);
            if (s)
                *s = (struct start){p, i};
            if (!s || pthread_create(&p->tid[i - 1], NULL, thread_main, s)) {
                free(s);
                p->threads = i; /* the threads made so far */
                task_pool_free(p);
                return NULL;
            }
        }
    }
    return p;
}

void task_pool_free(task_pool *p)
{
    if (!p)
        return;
    pthread_mutex_lock(&p->mu);
    p->quit = 1;
    pthread_cond_broadcast(&p->go);
    pthread_mutex_unlock(&p->mu);
    if (p->tid)
        for (int i = 1; i < p->threads; i++)
            pthread_join(p->tid[i - 1], NULL);
    free(p->tid);
    pthread_cond_destroy(&p->go);
    pthread_cond_destroy(&p->done);
    pthread_mutex_destroy(&p->mu);
    free(p);
}

int task_pool_threads(const task_pool *p) { return p ? p->threads : 1; }

void task_pool_run(task_pool *p, size_t n, void (*fn)(void *arg, size_t i, int worker), void *arg)
{
    if (!p || p->threads <= 1 || n <= 1) {
        for (size_t i = 0; i < n; i++)
            fn(arg, i, 0);
        return;
    }
    pthread_mutex_lock(&p->mu);
    p->n = n;
    p->fn = fn;
    p->arg = arg;
    atomic_store(&p->next, 0);
    p->busy = p->threads - 1;
    p->gen++;
    pthread_cond_broadcast(&p->go);
    pthread_mutex_unlock(&p->mu);
    work(p, 0);
    pthread_mutex_lock(&p->mu);
    while (p->busy)
        pthread_cond_wait(&p->done, &p->mu);
    pthread_mutex_unlock(&p->mu);
}

int task_pool_cores(void)
{
    long n = sysconf(_SC_NPROCESSORS_ONLN);
    return n < 1 ? 1 : n > 64 ? 64 : (int)n;
}
