/* A fixed pool of threads running one parallel loop at a time: task_pool_run(p, n, fn, arg)
 * calls fn(arg, i, worker) once for every i in [0, n), spread over the pool's threads and the
 * caller (worker in [0, task_pool_threads)), and returns when all calls are done. Used to
 * split a frame's integration and the re-march of dirty blocks; callers write results by
 * index, so the outcome never depends on the thread count or the schedule. A pool of one
 * thread (or NULL) runs the loop in the caller. */
#ifndef FCCMESH_GRID_TASK_POOL_H
#define FCCMESH_GRID_TASK_POOL_H
#include <stddef.h>

typedef struct task_pool task_pool;

/* threads: total, the caller included (<= 1: no extra thread). NULL on failure. */
task_pool *task_pool_new(int threads);
void task_pool_free(task_pool *p);
int task_pool_threads(const task_pool *p); /* 1 for NULL */
void task_pool_run(task_pool *p, size_t n, void (*fn)(void *arg, size_t i, int worker), void *arg);
/* The number of online cores (at least 1): the default of --threads. */
int task_pool_cores(void);

#endif
