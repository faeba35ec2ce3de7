#include "bench/benchlib.h"
#include <stdlib.h>
#include <string.h>
#include <time.h>

double bench_now_s(void)
{
    struct timespec ts;
    clock_gettime(CLOCK_MONOTONIC, &ts);
    return (double)ts.tv_sec + 1e-9 * (double)ts.tv_nsec;
}

double bench_memcpy_s(size_t bytes, int reps)
{
    char *a = malloc(bytes ? bytes : 1), *b = malloc(bytes ? bytes : 1);
    if (!a || !b) {
        free(a);
        free(b);
        return -1;
    }
    memset(a, 1, bytes);
    memset(b, 0, bytes);
    double best = 1e30;
    for (int i = 0; i < reps; i++) {
        double t0 = bench_now_s();
        memcpy(b, a, bytes);
        double t = bench_now_s() - t0;
        __asm__ volatile("" : : "r"(b) : "memory");
        if (t < best)
            best = t;
    }
    free(a);
    free(b);
    return best;
}
