/* C interface to the libcamera C++ glue (drivers/libcamera_glue.cpp, built only when
 * FCCMESH_HAVE_LIBCAMERA). One camera, one mono stream:
 *   GREY -> libcamera R8; Y16 and Z16 -> a 16-bit container mono format (R12, else R10),
 *   Z16 meaning the 16-bit values are depth in millimetres (e.g. a time-of-flight sensor).
 * Buffers come from FrameBufferAllocator and are mmap'ed (dmabuf planes); completed requests
 * are queued inside and signalled on an eventfd. lcg_next() hands out the oldest completed
 * frame (valid until the next lcg_next/lcg_stop) and requeues the previous one. */
#ifndef FCCMESH_DRIVERS_LIBCAMERA_GLUE_H
#define FCCMESH_DRIVERS_LIBCAMERA_GLUE_H
#include <stddef.h>
#include <stdint.h>
#include <stdio.h>

#ifdef __cplusplus
extern "C" {
#endif
#include "base/frame.h" /* a C header without its own extern "C" */

typedef struct lcg lcg;

typedef struct lcg_frame {
    const uint8_t *data;
    size_t bytesused;        /* as reported by the driver */
    uint32_t width, height, stride;
    uint64_t timestamp_ns;   /* CLOCK_MONOTONIC (sensor start of exposure) */
    uint64_t sequence;
    int ok;                  /* 0: the camera marked it failed */
} lcg_frame;

/* Acquire camera `id` and configure the stream (width/height 0 = the camera's default).
 * NULL with a message: no such camera (naming the cameras seen), format refused, busy... */
lcg *lcg_open(const char *id, frame_format fmt, uint32_t width, uint32_t height, char *err, size_t errlen);
int lcg_start(lcg *g, char *err, size_t errlen);        /* 0 or -1 */
int lcg_fd(lcg *g);                                     /* eventfd: readable when frames wait */
int lcg_next(lcg *g, lcg_frame *out);                   /* 1 frame, 0 none yet */
void lcg_stop(lcg *g);
void lcg_close(lcg *g);
int lcg_list(FILE *out);                                /* cameras seen; their count */

#ifdef __cplusplus
}
#endif
#endif
