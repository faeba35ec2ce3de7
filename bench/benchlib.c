#include "bench/benchlib.h"
#include "base/clock.h"
#include <stdio.h>
#include <stdlib.h>
#include <string.h>
#include <time.h>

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
        double t0 = fcc_now_s();
        memcpy(b, a, bytes);
        double t = fcc_now_s() - t0;
        __asm__ volatile("" : : "r"(b) : "memory");
        if (t < best)
            best = t;
    }
    free(a);
    free(b);
    return best;
}

bench_frame *bench_hold_frames(source *src, int n, const char *who)
{
    bench_frame *fr = calloc((size_t)(n > 0 ? n : 1), sizeof *fr);
    if (!fr)
        return NULL;
    for (int i = 0; i < n; i++) {
        frame f;
        if (source_next(src, &f, -1) != 1) {
            fprintf(stderr, "%s: %s\n", who, src->err);
            bench_free_frames(fr, i);
            return NULL;
        }
        fr[i].f = f;
        fr[i].data = malloc(f.size ? f.size : 1);
        if (!fr[i].data) {
            fprintf(stderr, "%s: out of memory\n", who);
            bench_free_frames(fr, i);
            return NULL;
        }
        memcpy(fr[i].data, f.data, f.size);
        fr[i].f.data = fr[i].data;
    }
    return fr;
}

void bench_free_frames(bench_frame *fr, int n)
{
    if (!fr)
        return;
    for (int i = 0; i < n; i++)
        free(fr[i].data);
    free(fr);
}
