/* Helpers shared by the benchmarks: a memcpy baseline, held frames (the clock: base/clock.h). */
#ifndef FCCMESH_BENCHLIB_H
#define FCCMESH_BENCHLIB_H
#include <stddef.h>

double bench_memcpy_s(size_t bytes, int reps); /* best time of reps memcpys of bytes */

/* `fccmesh-bench extract --lattice cubic ...` is handled here (bench/extract_cubic.c). */
int bench_extract_cubic(int argc, char **argv);
/* Frames read from a source and held (the source reuses its buffers): owned copies. */
#include "drivers/source.h"
typedef struct bench_frame {
    frame f;          /* f.data points at data */
    uint8_t *data;
} bench_frame;
/* Read n frames of src (-1 timeout: wait); NULL with a message naming who on stderr. */
bench_frame *bench_hold_frames(source *src, int n, const char *who);
void bench_free_frames(bench_frame *fr, int n);

/* A grid fused from simulated depth frames (bench/bench_accuracy.c): scene, spacing, path
 * (orbit|sphere|turntable), frames, image size, noise in mm. NULL with a message on stderr. */
struct grid;
struct grid *bench_scan_grid(const char *scene, double spacing, const char *path, int frames, int width, int height,
                             double noise_mm);
#endif
