/* Helpers shared by the benchmarks: a monotonic clock and a memcpy baseline. */
#ifndef FCCMESH_BENCHLIB_H
#define FCCMESH_BENCHLIB_H
#include <stddef.h>

double bench_now_s(void);                 /* CLOCK_MONOTONIC seconds */
double bench_memcpy_s(size_t bytes, int reps); /* best time of reps memcpys of bytes */

/* `fccmesh-bench extract --lattice cubic ...` is handled here (bench/extract_cubic.c). */
int bench_extract_cubic(int argc, char **argv);
#endif
