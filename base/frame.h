/* The frame model every source delivers.
 * Depth frames: Z16 (uint16 millimetres, 0 = no measurement) or F32 (float metres, 0 or
 * non-finite = none), with pinhole intrinsics and the sensor pose (camera to world: x right,
 * y down, z forward). Slice frames: Y16 or GREY, one layer of the volume: pixel (u, v) of
 * layer k is lattice point (u, v, k) (on fcc only pixels with u+v+k even are used), with a
 * threshold; the pose places the slice stack (identity: lattice coordinates). */
#ifndef FCCMESH_BASE_FRAME_H
#define FCCMESH_BASE_FRAME_H
#include <stddef.h>
#include <stdint.h>

typedef enum { FRAME_Z16 = 1, FRAME_F32 = 2, FRAME_Y16 = 3, FRAME_GREY = 4 } frame_format;

typedef struct frame_intrinsics { double fx, fy, cx, cy; } frame_intrinsics;
typedef struct frame_pose { double R[9]; double t[3]; } frame_pose; /* world = R*cam + t */

typedef struct frame {
    frame_format format;
    uint32_t width, height;
    uint32_t stride;          /* bytes per row */
    uint64_t timestamp_ns;    /* CLOCK_MONOTONIC or device time */
    uint64_t sequence;
    frame_intrinsics K;       /* depth only */
    frame_pose pose;
    int32_t layer;            /* slices: layer index; depth: -1 */
    uint16_t threshold;       /* slices: object iff pixel >= threshold */
    const uint8_t *data;      /* height*stride bytes; valid until the next call on its source */
    size_t size;
} frame;

const char *frame_format_name(frame_format f);  /* "Z16", "F32", "Y16", "GREY" */
int frame_format_bpp(frame_format f);           /* bytes per pixel, 0 if unknown */
/* Check a frame's header against its buffer: 0 ok, else -1 with a message in err. */
int frame_validate(const frame *f, char *err, size_t errlen);

#endif
